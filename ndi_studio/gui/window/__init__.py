"""The window itself (Open3D's ``open3d.visualization.gui``): the application and its
layout (``app``), the side panel (``panel``), the buttons' actions (``actions``), the
frames saved as pictures (``frames``), the screen and renderer set-up (``screen``) and
small widgets (``widgets``). It shows and drives a :class:`~ndi_studio.gui.session.Session`;
everything it computes comes from the session and the view geometry of
:mod:`ndi_studio.gui`."""

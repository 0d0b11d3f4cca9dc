"""The window's scripted actions (``--script``): malformed ones are refused before any
window opens. (The whole scripted run under Xvfb with a picture after every item is
not in the suite yet: Filament on Mesa's llvmpipe still stalls now and then in it.)"""

from __future__ import annotations

import pytest

@pytest.mark.parametrize("bad, why", [("corner:1;2", "takes 3 number"), ("edges:v3", "v1, v2 or auto"),
                                      ("cancel:lunch", "takes a step"), ("frobnicate", "frobnicate")])
def test_gui_script_refuses_bad_actions(bad, why, capsys):
    from ndi_studio.cli import gui as gui_cli

    assert gui_cli.main(["--script", f"scan,{bad}"]) == 2
    assert why in capsys.readouterr().err

"""Surface geometry every step shares, owned by none: the surface query (nearest
point, normal, projection onto a mesh: ``poses``), mesh topology (``topology``),
boundary loops (``boundary``), PCA scan axes (``directions``) and pass ordering
(``ordering``). Millimetres, robot base frame."""

"""Sample parts with known true surfaces, random parts, the cell cases and the
simulated scanner (mm, robot base frame)."""

#: the bundled sample parts (:func:`ndi_studio.samples.parts.make_part`)
PART_NAMES: tuple[str, ...] = ("plate", "airfoil", "nosecone", "stiffener", "taper", "plate_hole")

"""Types of the C decoder built from _rlefill.c."""

def fill(out: object, stream: object, height: int, width: int, layout_b: bool,
         column: bool) -> None: ...

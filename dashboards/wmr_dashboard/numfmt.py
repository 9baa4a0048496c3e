"""Numbers formatted as Rust's `{:.Ne}` does, so tables here match the Rust tools' to the digit.

Rust writes the exponent without a sign for positive powers and without zero padding
(`5.39e-6`, `3.000e0`, `1.20e2`), Python with both (`5.39e-06`, `3.000e+00`); infinities are
`inf`/`-inf` and NaN is `NaN` in Rust.
"""

from __future__ import annotations

import math


def rust_e(x: float, digits: int) -> str:
    """`format!("{:.digits$e}", x)`."""
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    mant, exp = f"{x:.{digits}e}".split("e")
    return f"{mant}e{int(exp)}"

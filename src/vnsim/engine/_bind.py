"""Moved to :mod:`vnsim.kernel.binding` (the kernel layer, below blocks and engines); this name stays
for code written against it until every caller imports the new one."""

from vnsim.kernel.binding import LIBM, SCALAR, ELEMENTARY, BindError, bind, dispatch, install_numba_overloads  # noqa: F401

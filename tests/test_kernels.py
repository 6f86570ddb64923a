"""vehsim.kernels: the shims mean on numba scalars exactly what they mean on numpy arrays (NaN,
infinities and signed zeros included), and KernelLaw derives a record from a dataclass's fields."""

import dataclasses
import itertools
import pickle

import numpy as np
import pytest

from vehsim import kernels

SPECIAL = (np.nan, np.inf, -np.inf, 0.0, -0.0, 1.0, -1.0, 0.5, -2.5, 1e300, 5e-324)


def _same(a, b) -> bool:
    """Bitwise equality of two float results: NaN equals NaN, 0.0 differs from -0.0."""
    a, b = np.float64(a), np.float64(b)
    return (np.isnan(a) and np.isnan(b)) or (a == b and np.signbit(a) == np.signbit(b))


def _compiled(shim, arity):
    numba = pytest.importorskip("numba")
    kernels.register_with_numba()
    if arity == 1:
        return numba.njit(lambda x: shim(x))
    if arity == 2:
        return numba.njit(lambda x, y: shim(x, y))
    return numba.njit(lambda x, y, z: shim(x, y, z))


def test_every_shim_is_covered_here():
    assert {s.__name__ for s in kernels.SHIMS} == {"where", "minimum", "maximum", "clip", "to_index"}


@pytest.mark.parametrize("shim", [kernels.minimum, kernels.maximum], ids=lambda f: f.__name__)
def test_compiled_minimum_and_maximum_propagate_nan_and_zero_signs_as_numpy(shim):
    compiled = _compiled(shim, 2)
    reference = {"minimum": np.minimum, "maximum": np.maximum}[shim.__name__]
    for a, b in itertools.product(SPECIAL, repeat=2):
        expected = reference(np.float64(a), np.float64(b))
        assert _same(shim(np.float64(a), np.float64(b)), expected), (a, b)     # the numpy path
        assert _same(compiled(a, b), expected), (shim.__name__, a, b)


def test_compiled_clip_propagates_nan_as_numpy():
    compiled = _compiled(kernels.clip, 3)
    bounds = [(-1.0, 1.0), (0.0, 0.0), (-0.0, 0.0), (-np.inf, np.inf), (0.0, np.nan)]
    for x, (low, high) in itertools.product(SPECIAL, bounds):
        expected = np.minimum(np.maximum(np.float64(x), low), high)
        if not np.isnan(high):    # numpy's own clip: the same value (it may pick the other zero of -0.0 <= 0.0)
            assert np.float64(np.clip(np.float64(x), low, high)) == expected or np.isnan(expected), (x, low, high)
        assert _same(kernels.clip(np.float64(x), low, high), expected)
        assert _same(compiled(x, low, high), expected), (x, low, high)
    assert np.isnan(compiled(np.nan, -1.0, 1.0))          # was -1.0 before the NaN rule


def test_compiled_where_selects_as_numpy():
    compiled = _compiled(kernels.where, 3)
    for condition, a, b in itertools.product((True, False), SPECIAL[:5], SPECIAL[:5]):
        assert _same(compiled(condition, a, b), np.where(condition, a, b)), (condition, a, b)
    numba = pytest.importorskip("numba")
    sign = numba.njit(lambda x: kernels.where(x > 0.0, 1.0, -1.0))
    for x in SPECIAL:           # a comparison with NaN is False on both engines
        assert _same(sign(x), np.where(np.float64(x) > 0.0, 1.0, -1.0)), x


def test_compiled_to_index_truncates_as_astype_on_its_domain():
    compiled = _compiled(kernels.to_index, 1)
    for u in (0.0, -0.0, 5e-324, 0.999999, 1.0, 2.5, 4097.9, 1e15):
        assert compiled(u) == int(kernels.to_index(np.float64(u))), u


def test_a_kernel_law_record_is_its_numeric_fields_plus_derived():
    @dataclasses.dataclass(frozen=True)
    class Spring(kernels.KernelLaw):
        stiffness: float = 2.0
        table: np.ndarray = dataclasses.field(default_factory=lambda: np.arange(3))
        label: str = "spring"
        flag: bool = True

        def derived(self):
            return {"double_stiffness": 2 * self.stiffness}

        def kernel(x, p):
            return -p.stiffness * x

    spring = Spring(3.0)
    record = spring.record()
    assert record._fields == ("stiffness", "table", "flag", "double_stiffness")
    assert record.table.dtype == np.float64 and record.flag == 1.0 and record.double_stiffness == 6.0
    assert spring.record() is record                                       # cached
    assert type(Spring(4.0).record()) is type(record)                       # one type per class
    assert spring.kernel(2.0, record) == -6.0                               # a plain function became static
    copy = pickle.loads(pickle.dumps(record))                                # the type is found by name
    assert type(copy) is type(record) and np.array_equal(copy.table, record.table)

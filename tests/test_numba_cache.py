"""numba's cache, read (wbmpc.core.numba_cache)."""

from wbmpc.core.numba_cache import cached
from wbmpc.core.robot import load_robot
from wbmpc.wholebody import iteration_kernels
from wbmpc.wholebody.ik import WholeBodyIK


def test_a_compiled_kernel_is_cached_and_anything_else_is_not():
    WholeBodyIK(load_robot("talos"))  # its kernels compiled (or loaded) and cached
    assert cached((iteration_kernels.step, iteration_kernels.advance))
    assert not cached((object(),))

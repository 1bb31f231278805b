"""numba's cache, read (wbmpc.core.numba_cache)."""

from wbmpc.core.numba_cache import cached, compile_notice
from wbmpc.core.robot import load_robot
from wbmpc.wholebody import iteration_kernels
from wbmpc.wholebody.ik import WholeBodyIK


def test_a_compiled_kernel_is_cached_and_anything_else_is_not():
    WholeBodyIK(load_robot("talos"))  # its kernels compiled (or loaded) and cached
    assert cached((iteration_kernels.step, iteration_kernels.advance))
    assert not cached((object(),))
    kernels = (iteration_kernels.step, iteration_kernels.advance)
    assert compile_notice(kernels, "the whole-body IK") is None
    line = compile_notice((object(),), "the control tick")
    assert line == "compiling the control tick (numba, first run only: cached for the next ones)"


def test_the_cache_is_keyed_by_every_kernel_source_and_by_nothing_else(tmp_path):
    from wbmpc.core.numba_cache import sources_key

    (tmp_path / "sub").mkdir()
    caller = tmp_path / "caller.py"
    callee = tmp_path / "sub" / "callee.py"
    plain = tmp_path / "plain.py"
    caller.write_text("from numba import njit\n@njit\ndef f(x):\n    return g(x)\n")
    callee.write_text("from numba import njit\nK = 1\n@njit\ndef g(x):\n    return x + K\n")
    plain.write_text("A = 1\n")
    key = sources_key(tmp_path)
    plain.write_text("A = 2\n")  # no kernel here: the cache holds
    assert sources_key(tmp_path) == key
    callee.write_text(callee.read_text().replace("K = 1", "K = 2"))  # the callee's constant
    assert sources_key(tmp_path) != key  # (numba alone would keep f's stale code)


def test_the_cache_directory_is_the_users_keyed_once_or_beside_the_sources(tmp_path):
    from wbmpc.core.numba_cache import cache_directory, configure

    user = {"NUMBA_CACHE_DIR": str(tmp_path / "mine")}
    keyed = cache_directory("abc", user)
    assert keyed == tmp_path / "mine" / "wbmpc-abc"
    assert cache_directory("abc", {"NUMBA_CACHE_DIR": str(keyed)}) == keyed  # a child's
    package = tmp_path / "pkg"
    package.mkdir()
    assert cache_directory("abc", {}, package) == package / "__pycache__" / "numba-abc"
    environ = dict(user)
    directory = configure(environ)
    assert environ["NUMBA_CACHE_DIR"] == str(directory) and directory.parent == tmp_path / "mine"


def test_the_caches_of_earlier_sources_are_pruned_and_the_current_kept(tmp_path):
    from wbmpc.core.numba_cache import prune_stale

    current, old, other = (tmp_path / name for name in ("numba-new", "numba-old", "keep"))
    for directory in (current, old, other):
        (directory / "sub").mkdir(parents=True)
        (directory / "sub" / "f.nbc").write_bytes(b"x")
    assert prune_stale(current) == [old]
    assert current.is_dir() and other.is_dir() and not old.exists()

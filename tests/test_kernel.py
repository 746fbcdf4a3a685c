"""The kernel layer's contract: what ``bind`` refuses, the declared roles and hooks, the cache patch.

``bind`` copies block math with its globals rebound; what it cannot rebind (a name nobody
supplies, a role the binding lacks, a helper reached as ``module.helper``, a function held by
a default argument) would silently keep NumPy's functions or an unbound role, so it refuses
them with the function's name, file and line.
"""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import vnsim.metrics.booking as booking
from vnsim.kernel import binding, cache, roles
from vnsim.kernel.binding import BindError
from vnsim.kernel.roles import model_rhs
from vnsim.metrics.booking import weighted_norm


def _free_name(x):
    return undefined_helper(x)  # noqa: F821 (the case under test)


def _role_user(x, out):
    model_rhs(x, x, x, x, out)


def _through_attribute(x):
    return booking.weighted_norm(x, x)


def _by_name(x):
    return weighted_norm(x, x)


def _default_holder(x, f=weighted_norm):
    return f(x, x)


def test_bind_refuses_a_free_name_nobody_supplies():
    with pytest.raises(BindError, match=r"_free_name .*test_kernel.py:\d+\).* 'undefined_helper'"):
        binding.bind(_free_name, binding.LIBM, {})


def test_bind_refuses_a_role_the_binding_does_not_supply():
    with pytest.raises(BindError, match=r"_role_user .* uses the role 'model_rhs'"):
        binding.bind(_role_user, binding.LIBM, {})
    bound = binding.bind(_role_user, binding.LIBM, {"model_rhs": lambda x, xh, w, p, out: out.fill(7.0)})
    out = np.zeros(2)
    bound(np.zeros(2), out)
    assert out.tolist() == [7.0, 7.0]


def test_bind_refuses_a_helper_reached_through_an_attribute():
    with pytest.raises(BindError, match=r"booking\.weighted_norm through an attribute.*"
                                        r"from vnsim\.metrics\.booking import weighted_norm"):
        binding.bind(_through_attribute, binding.LIBM, {})
    x = np.array([3.0, -2.0])
    assert binding.bind(_by_name, binding.LIBM, {})(x) == 9.0  # the same helper by name binds: max(3·3, −2·2)


def test_bind_refuses_a_function_held_by_a_default_argument():
    with pytest.raises(BindError, match=r"_default_holder .* holds the function 'weighted_norm' in a default"):
        binding.bind(_default_holder, binding.LIBM, {})


def test_bind_refuses_names_that_are_neither_roles_nor_hooks():
    """A misspelt or renamed hook is an error, not a silent no-op."""
    with pytest.raises(BindError, match=r"'link_transmision', which is neither a role nor a hook"):
        binding.bind(_by_name, binding.LIBM, {"link_transmision": _by_name})


def test_an_unbound_role_says_what_it_is():
    with pytest.raises(roles.RoleError, match=r"model_rhs\(x, xh, w, p, out\) is a role"):
        model_rhs(1, 2, 3, 4, 5)


def test_every_role_the_engines_bind_is_declared_and_every_hook_exists():
    """The contract in one place: the roles the engines supply are the declared ones, with the
    declared arguments; each declared hook is a function of the engine's semantics or the channel."""
    import inspect

    from vnsim.channel import base as channel_base
    from vnsim.engine import fast, semantics

    scn = vnsim_scenario()
    supplied = fast.kernel_roles(scn, scn.triggers[0])
    assert set(supplied) <= set(roles.ROLES)
    block_roles = semantics.roles(scn.model, scn.channel, scn.triggers[0])
    assert set(block_roles) <= set(roles.ROLES)
    for name, fn in block_roles.items():
        params = tuple(inspect.signature(fn).parameters)
        assert len(params) == len(roles.ROLES[name].args), (name, params)
    homes = {"link_transmission": semantics, "grid_check": semantics, "deliver": channel_base}
    assert set(homes) == set(roles.HOOKS)
    for name, mod in homes.items():
        assert inspect.isfunction(getattr(mod, name)), name


def vnsim_scenario():
    import vnsim

    return vnsim.load_scenario("paper/states", runs=1)


def test_numba_is_in_the_pinned_range_and_the_cache_patch_is_in_front():
    """The cache patch uses numba's private locator list: the pin in pyproject.toml bounds the numba
    it was checked with, and the package's stamped locators are the first numba tries."""
    import tomllib

    from numba.core import caching
    from packaging.requirements import Requirement

    pyproject = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    reqs = [Requirement(r) for r in pyproject["project"]["dependencies"]]
    numba_req = next(r for r in reqs if r.name == "numba")
    assert numba_req.specifier.contains(importlib.metadata.version("numba")), numba_req
    assert any(s.operator == "<" for s in numba_req.specifier), "pin an upper bound: the patch is numba-private"
    cache.install()
    first = caching.CacheImpl._locator_classes[0]
    assert first.__name__.startswith("Vnsim") and first.get_source_stamp is not None


def test_the_source_tag_of_a_user_block_follows_its_file(tmp_path):
    """A block from outside the package is cached under the hash of its sources: edit the file,
    and its kernels get new names (new cache entries), never a stale compiled copy."""
    mod = tmp_path / "user_channel_mod.py"
    src = textwrap.dedent('''
        from vnsim.channel.ideal import Ideal

        class UserIdeal(Ideal):
            """An ideal channel subclassed outside the package."""
        ''')
    mod.write_text(src)
    sys.path.insert(0, str(tmp_path))
    try:
        import user_channel_mod

        t1 = cache.source_tag((user_channel_mod.UserIdeal,))
        mod.write_text(src + "\n# an edit\n")
        t2 = cache.source_tag((user_channel_mod.UserIdeal,))
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("user_channel_mod", None)
    assert t1 and t2 and t1 != t2
    from vnsim.channel.ideal import Ideal

    assert cache.source_tag((Ideal,)) == ""  # the package's own: the stamp knows them


@pytest.mark.slow
def test_a_user_model_is_cached_on_disk(tmp_path):
    """The model of tests/test_models.py (outside the package) compiles once; a second process
    loads its kernel from numba's cache (the compile notice's check says so before running)."""
    tests = Path(__file__).parent
    code = textwrap.dedent(f'''
        import sys
        sys.path.insert(0, {str(tests)!r})
        from test_models import Scalar
        from helpers import make_scenario
        from vnsim.channel.ideal import Ideal
        from vnsim.codec.quantizer import BoxQuantizer
        from vnsim.triggers import Periodic
        from vnsim.engine import fast
        scn = make_scenario(Scalar(), Ideal(packets=30), Periodic("P", 0.05), BoxQuantizer(packets=30, U0=2.0),
                            runs=1, horizon=0.2)
        k = fast.kernel(scn, scn.triggers[0])
        print("cached", fast.cached_on_disk(k))
        fast.run_chunk(scn, scn.triggers[0], [0])
        ''')
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PATH": "/usr/bin:/bin"}
    import os

    env = {**os.environ, **env}
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=900)
            for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr[-2000:]
    assert "cached False" in runs[0].stdout
    assert "cached True" in runs[1].stdout

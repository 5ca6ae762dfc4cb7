"""`import jaxocc` loads gymnax's base class and spaces but none of gymnax's envs (nor seaborn),
and gymnax imported after (or before) jaxocc works as always, with the same classes."""
import subprocess
import sys

import pytest

PROBE = """
import sys
{first}
import jaxocc
from jaxocc.sim import gymnax_base
loaded = sorted(m for m in ("seaborn", "matplotlib.pyplot", "gymnax.environments.misc.pong",
                            "gymnax.environments.classic_control") if m in sys.modules)
print("loaded after import jaxocc:", loaded)
import gymnax
from gymnax.environments import environment, spaces
from gymnax.wrappers.purerl import LogWrapper
import jax
env, params = gymnax.make("CartPole-v1")
assert env.action_space(params).n == 2
assert environment is gymnax_base.environment and spaces is gymnax_base.spaces
assert gymnax.environments.spaces.Discrete is spaces.Discrete is gymnax_base.spaces.Discrete
scene = jaxocc.make("curved_road")
assert isinstance(scene, gymnax.environments.environment.Environment)
assert isinstance(scene.action_space(scene.default_params), spaces.Box)
obs, state = LogWrapper(scene).reset(jax.random.PRNGKey(0), scene.default_params)
print("ok", obs.shape)
"""


def probe(first: str = "") -> str:
    res = subprocess.run([sys.executable, "-c", PROBE.format(first=first)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    return res.stdout


def test_import_jaxocc_loads_no_gymnax_env_and_gymnax_still_works():
    out = probe()
    assert "loaded after import jaxocc: []" in out and "ok (" in out


@pytest.mark.parametrize("first", ["import gymnax", "import gymnax.environments.spaces"])
def test_gymnax_imported_first_is_used_as_it_is(first):
    assert "ok (" in probe(first)

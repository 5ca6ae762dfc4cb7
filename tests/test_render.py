import jax
import jax.numpy as jnp
import matplotlib.image
import pytest

from jaxocc.sim.render import render


@pytest.mark.parametrize("scene_fixture", ["crossing", "curved"])
def test_render_writes_a_png(tmp_path, request, scene_fixture):
    env = request.getfixturevalue(scene_fixture)
    params = env.make_params(difficulty=5)
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    obs, state, *_ = env.step_env(None, state, jnp.array([8.0, 0.0]), params)
    path = render(tmp_path / "scene.png", env, state, obs, params)
    image = matplotlib.image.imread(path)
    assert image.shape[0] > 300 and image.shape[1] > 600
    assert image[..., :3].std() > 0.05  # not blank

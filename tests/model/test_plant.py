import numpy as np
import pytest
import scipy.integrate

from ebvs_cert.exceptions import ConfigError
from ebvs_cert.model.plant import PlantModel
from ebvs_cert.setup import Plant


def test_switch_limits():
    m = PlantModel(Plant())
    p = Plant()
    assert m.plant.params_at(1.0)[0] == pytest.approx(p.p1_fwd)
    assert m.plant.params_at(-1.0)[2] == pytest.approx(p.p3_bwd)
    assert m.plant.params_at(0.0)[1] == pytest.approx(0.5 * (p.p2_fwd + p.p2_bwd))


def test_iosystem_matches_direct_integration():
    import control

    m = PlantModel(Plant(), u_max=0.2, tau=0.05)
    sysio = m.as_iosystem()
    t = np.linspace(0, 2, 401)
    u = 0.3 * np.sin(3 * t)
    r = control.input_output_response(sysio, t, u, X0=[0.0, 0.0, 0.0], solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})
    # python-control interpolates the sampled input linearly: the reference does the same
    sol = scipy.integrate.solve_ivp(lambda tt, x: m.rhs(x, np.interp(tt, t, u)), (0, 2), [0, 0, 0], t_eval=t,
                                    rtol=1e-10, atol=1e-12, max_step=0.005)
    np.testing.assert_allclose(r.outputs[0], sol.y[0], atol=1e-6)


def test_saturation_and_bad_values():
    m = PlantModel(Plant(), u_max=0.1)
    assert float(m.saturate(0.5)) == 0.1
    with pytest.raises(ConfigError):
        PlantModel(Plant(), tau=-1.0)

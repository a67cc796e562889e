"""``Swimmer(hydrodynamics=...)``: the model as a strategy of the swimmer.

References: a plain swimmer with the same coefficients (an ``RFT`` model must reproduce it bit
for bit), :func:`magswim.hydro.slender_body_coefficients` (the reference coefficients of a
``SlenderBody`` swimmer), and the swimmer's own dict form (round trips).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from magswim import hydro
from magswim.model import Swimmer, kinematics
from magswim.presets import PAPER, paper_swimmer

SB = hydro.SlenderBody(PAPER.viscosity, PAPER.link_radius)


def _sb_swimmer(model=SB):
    return paper_swimmer().replace(hydrodynamics=model)


# ------------------------------------------------------------------ RFT models
def test_rft_model_equals_plain_swimmer_bit_for_bit():
    plain = paper_swimmer()
    model = hydro.RFT(tuple(plain.xi_t.tolist()), tuple(plain.xi_n.tolist()))
    sw = plain.replace(hydrodynamics=model)
    assert sw.is_local and plain.is_local
    assert np.array_equal(sw.packed(), plain.packed())
    th = np.random.default_rng(0).normal(size=(20, 2))
    u = np.random.default_rng(1).normal(size=(20, 2)) * 1e-3
    assert np.array_equal(kinematics.rhs(th, u, sw), kinematics.rhs(th, u, plain))


def test_rft_model_supplies_the_coefficients():
    model = hydro.RFT(xi_t=(0.7, 0.8), xi_n=(1.5, 1.9))
    sw = Swimmer(lengths=[1.0, 2.0], volumes=1.0, magnetization=1.0, m_t=1.0, m_n=0.0,
                 hydrodynamics=model)
    assert sw.xi_t.tolist() == [0.7, 0.8] and sw.xi_n.tolist() == [1.5, 1.9]
    # the same values given twice are fine, different ones are refused
    Swimmer(lengths=[1.0, 2.0], volumes=1.0, magnetization=1.0, m_t=1.0, m_n=0.0,
            xi_t=[0.7, 0.8], xi_n=[1.5, 1.9], hydrodynamics=model)
    with pytest.raises(ValueError, match="xi_t = .* conflicts with hydrodynamics=RFT"):
        Swimmer(lengths=[1.0, 2.0], volumes=1.0, magnetization=1.0, m_t=1.0, m_n=0.0,
                xi_t=0.5, hydrodynamics=model)


def test_wall_rft_model_is_local_with_the_wall_coefficients():
    a, gap = PAPER.link_radius, 1e-3
    model = hydro.RFT.from_slender_body(PAPER.viscosity, PAPER.link_length / a,
                                        wall=hydro.Wall(gap), radius=a)
    sw = paper_swimmer().replace(hydrodynamics=model)
    xt, xn = hydro.wall_coefficients(PAPER.viscosity, gap / a)
    assert sw.is_local
    np.testing.assert_array_equal(sw.xi_t, [xt, xt])
    np.testing.assert_array_equal(sw.xi_n, [xn, xn])


def test_replace_follows_the_model():
    plain = paper_swimmer()
    sw = plain.replace(hydrodynamics=hydro.RFT(1.0, 2.0))
    assert sw.xi_t.tolist() == [1.0, 1.0]
    back = sw.replace(hydrodynamics=None)  # keeps the model's coefficients
    assert back.hydrodynamics is None and back.xi_n.tolist() == [2.0, 2.0]
    sb = _sb_swimmer()
    longer = sb.replace(lengths=[1e-2, 5e-3])  # reference coefficients recomputed
    xt, xn = hydro.slender_body_coefficients(PAPER.viscosity, np.array([40.0, 20.0]))
    np.testing.assert_allclose(longer.xi_n, xn, rtol=1e-15)
    with pytest.raises(ValueError, match="conflicts"):
        sw.replace(xi_t=3.0)


def test_batches_of_rft_model_swimmers():
    model = hydro.RFT(0.5, 1.0)
    sws = [Swimmer(lengths=[1.0, L], volumes=1.0, magnetization=1.0, m_t=[1.0, 2.0], m_n=0.0,
                   hydrodynamics=model) for L in (1.0, 1.5, 2.0)]
    batch = Swimmer.stack(sws)
    assert batch.batch_shape == (3,) and batch.hydrodynamics == model
    assert batch[1].hydrodynamics == model
    assert np.array_equal(batch[1].packed(), sws[1].packed())
    with pytest.raises(ValueError, match="one hydrodynamics model shared"):
        Swimmer.stack([sws[0], sws[1].replace(hydrodynamics=None)])


# ------------------------------------------------------------------ SlenderBody models
def test_slender_body_reference_coefficients():
    sb = _sb_swimmer()
    assert not sb.is_local
    xt, xn = hydro.slender_body_coefficients(PAPER.viscosity,
                                             PAPER.link_length / PAPER.link_radius)
    np.testing.assert_array_equal(sb.xi_t, [xt, xt])
    np.testing.assert_array_equal(sb.xi_n, [xn, xn])
    assert "hydrodynamics=SlenderBody(" in repr(sb)
    assert repr(paper_swimmer()) == "Swimmer(N=2, lengths=[5.0, 5.0] mm)"  # unchanged


def test_rft_only_paths_refuse_a_slender_body_swimmer():
    sb = _sb_swimmer()
    msg = r"supports resistive force theory only; this swimmer has hydrodynamics=SlenderBody\("
    with pytest.raises(ValueError, match=msg):
        sb.packed()
    with pytest.raises(ValueError, match=msg):
        kinematics.connection(np.zeros(2), sb)  # the RFT force integrals written out
    # the mobility takes the model's way instead (tests/simulate/test_batch_model_way.py)
    assert np.all(np.isfinite(kinematics.G_matrix(np.zeros(2), sb)))
    # one line
    with pytest.raises(ValueError) as exc:
        sb.packed()
    assert "\n" not in str(exc.value)


def test_slender_body_swimmers_are_single():
    sb = _sb_swimmer()
    with pytest.raises(ValueError, match=r"single parameter set \(batch_shape \(\)\)"):
        Swimmer(lengths=[[5e-3, 5e-3], [4e-3, 5e-3]], volumes=1e-9, magnetization=1.0,
                m_t=1.0, m_n=0.0, hydrodynamics=SB)
    with pytest.raises(ValueError, match=r"single parameter set \(batch_shape \(\)\)"):
        sb.replace(magnetization=[1.0, 2.0])
    with pytest.raises(ValueError, match="cannot be batched"):
        Swimmer.stack([sb, sb])
    with pytest.raises(IndexError):
        sb[0]


def test_slender_body_needs_slender_links():
    with pytest.raises(ValueError, match="lengths / radius must be >= 4"):
        paper_swimmer().replace(hydrodynamics=hydro.SlenderBody(1.0, 2e-3))
    with pytest.raises(ValueError, match="radius has 3 entries"):
        paper_swimmer().replace(hydrodynamics=hydro.SlenderBody(1.0, (1e-4, 1e-4, 1e-4)))


@pytest.mark.parametrize("bad", ["slender", {"model": "SlenderBody"}, 1.0,
                                 hydro.Wall(1e-3)])
def test_bad_hydrodynamics_type_is_refused(bad):
    with pytest.raises(ValueError, match="hydrodynamics must be None, a magswim.hydro.RFT or a "
                                         "magswim.hydro.SlenderBody"):
        paper_swimmer().replace(hydrodynamics=bad)


def test_xi_required_without_model():
    with pytest.raises(ValueError, match="xi_t and xi_n .* are required unless hydrodynamics"):
        Swimmer(lengths=[1.0, 1.0], volumes=1.0, magnetization=1.0, m_t=1.0, m_n=0.0)


# ------------------------------------------------------------------ dict round trips
@pytest.mark.parametrize("model", [
    None,
    hydro.RFT(0.5, (1.0, 1.2)),
    hydro.RFT.from_slender_body(1.41, 20.0, wall=hydro.Wall(1e-3), radius=0.25e-3),
    SB,
    hydro.SlenderBody(1.0, (0.25e-3, 0.2e-3), points_per_link=8, profile="cylinder",
                      wall=hydro.Wall(0.5e-3), blob_factor=1.5),
], ids=["none", "rft", "rft-wall", "slender", "slender-wall"])
def test_dict_round_trip(model):
    sw = paper_swimmer().replace(hydrodynamics=model)
    d = json.loads(json.dumps(sw.to_dict()))  # JSON-able
    back = Swimmer.from_dict(d)
    assert back.hydrodynamics == model
    assert repr(back) == repr(sw)
    for name in ("lengths", "volumes", "magnetization", "m_t", "m_n", "xi_t", "xi_n",
                 "stiffness", "rest_angles"):
        assert np.array_equal(getattr(back, name), getattr(sw, name)), name
    assert ("hydrodynamics" in d) == (model is not None)  # plain dicts as before


def test_from_dict_refuses_a_bad_model_dict():
    d = paper_swimmer().to_dict()
    d["hydrodynamics"] = {"model": "Stokes"}
    with pytest.raises(ValueError, match="'model' 'RFT' or 'SlenderBody'"):
        Swimmer.from_dict(d)
    d["hydrodynamics"] = {"model": "SlenderBody", "viscosity": 1.0, "radius": 1e-4,
                          "colour": "red"}
    with pytest.raises(ValueError, match="does not describe a SlenderBody"):
        Swimmer.from_dict(d)

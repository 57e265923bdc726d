"""Networks of section 2.4: parameter counts against the dissertation's, input sizes, the head."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dmptools import DMP, nets
from dmptools.nets.head import ParameterHead, tau_floor

# Our counts where they differ from the published ones (docs/training.md explains each).
OURS = {"cimednet": 720_815, "cimednet-plus": 7_995}


@pytest.mark.parametrize("name", nets.NAMES)
def test_parameter_counts_against_the_dissertation(name):
    published = nets.PUBLISHED_PARAMETERS[name]
    dmp = nets.n_trainable(nets.build(name, "dmp"))
    aldmp = nets.n_trainable(nets.build(name, "aldmp"))
    assert dmp == OURS.get(name, published)
    if name not in OURS:
        assert dmp == published
    # one more output neuron: as many more parameters as the last hidden layer has neurons, plus a bias
    # (2.5.2.1: 36 for IMEDNet and CIMEDNet, 46 for VIMEDNet)
    assert aldmp - dmp == (46 if name == "vimednet" else 36)


def test_published_cimednet_sizes_match_other_inputs():
    """The published 60 and 80 px CIMEDNet counts are our network's at 120 and 200 px."""
    assert nets.n_trainable(nets.build("cimednet", image_size=120)) == nets.PUBLISHED_CIMEDNET_BY_SIZE[60]
    assert nets.n_trainable(nets.build("cimednet", image_size=200)) == nets.PUBLISHED_CIMEDNET_BY_SIZE[80]
    # while at 60 and 80 px the first fully connected layer is 20 * 12^2 -> 600 and 20 * 17^2 -> 600
    assert nets.n_trainable(nets.build("cimednet", image_size=60)) == 720_815 + 600 * 20 * (144 - 49)
    assert nets.n_trainable(nets.build("cimednet", image_size=80)) == 720_815 + 600 * 20 * (289 - 49)


@pytest.mark.parametrize("name", ["cimednet-plus", "vimednet"])
def test_variable_size_networks_take_any_size(name):
    model = nets.build(name, image_size=80).eval()
    for size in (16, 40, 61, 200):
        out = model(torch.rand(2, size, size))
        assert out.shape == (2, 55) and torch.isfinite(out).all()
    assert model(torch.rand(1, 1, 90, 70)).shape == (1, 55)  # not even square


@pytest.mark.parametrize("name", ["imednet", "cimednet-fc", "cimednet"])
def test_fixed_size_networks_refuse_other_sizes(name):
    model = nets.build(name, image_size=40).eval()
    assert model(torch.rand(3, 40, 40)).shape == (3, 55)
    with pytest.raises(ValueError, match="40 x 40"):
        model(torch.rand(3, 60, 60))


def test_bad_names_and_heads():
    with pytest.raises(ValueError, match="unknown network"):
        nets.build("resnet")
    with pytest.raises(ValueError, match="head"):
        nets.build("cimednet", head="spline")
    with pytest.raises(ValueError, match="image_size"):
        nets.build("cimednet", image_size=8)


def test_classifier_convolutions_fit_every_conv_network():
    clf = nets.DigitClassifier(40)
    for name in ("cimednet-fc", "cimednet", "cimednet-plus", "vimednet"):
        model = nets.build(name)
        model.features.load_state_dict(clf.features.state_dict())
        for a, b in zip(model.features.parameters(), clf.features.parameters()):
            assert torch.equal(a, b)
    assert nets.build("imednet").features is None


def test_head_standardisation_and_tau_slope():
    spec = DMP()
    head = nets.head_for(spec)
    rng = np.random.default_rng(0)
    params = np.concatenate([rng.normal(0, 1e4, (200, 50)), rng.uniform(1.0, 5.0, (200, 1)),
                             rng.normal(20, 5, (200, 4))], 1)
    head.fit(torch.tensor(params))
    u = torch.zeros(1, 55, dtype=torch.float64, requires_grad=True)
    p = head(u.float()).double()
    assert np.allclose(p.detach().numpy()[0], params.mean(0), rtol=1e-5, atol=1e-3)
    t = spec.tau_index
    p[0, t].backward()  # d tau / d u_tau at 0 is the standardised slope
    assert u.grad[0, t].item() == pytest.approx(params[:, t].std(), rel=1e-4)
    z = head.standardise(torch.tensor(params, dtype=torch.float32))
    assert torch.allclose(z[:, :50].std(0), torch.ones(50), atol=1e-2)


def test_no_output_makes_a_rollout_diverge():
    """Whatever the body outputs, tau stays above alpha_z dt / 2 and the rollout stays bounded."""
    spec = DMP()
    head = nets.head_for(spec)
    head.fit(torch.tensor(np.concatenate([np.zeros((4, 50)), np.full((4, 1), 3.0), np.full((4, 4), 20.0)], 1)))
    u = torch.zeros(5, 55)
    u[:, spec.tau_index] = torch.tensor([-1e9, -1e4, -30.0, 0.0, 1e3])
    p = head(u)
    tau = p[:, spec.tau_index]
    assert (tau >= tau_floor(spec)).all() and tau_floor(spec) == pytest.approx(0.24)  # softplus may reach 0
    y = spec.rollout(p.double().numpy(), 301)
    assert np.isfinite(y).all() and np.abs(y - 20.0).max() < 1e-6  # zero forcing: stays at start = goal


def test_head_refuses_bad_training_parameters():
    head = ParameterHead(55, 50, 0.24)
    with pytest.raises(ValueError, match="NaN"):
        head.fit(torch.full((3, 55), float("nan")))
    with pytest.raises(ValueError, match="floor"):
        head.fit(torch.zeros(3, 55))  # tau = 0
    with pytest.raises(ValueError, match="shape"):
        head.fit(torch.zeros(3, 54))

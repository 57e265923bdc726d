"""The digit classifier of section 2.4.2: shapes, determinism, and accuracy on synthetic digits."""

from __future__ import annotations

import pytest
import torch

from dmptools.digits import DigitSettings, generate_digits
from dmptools.nets import DigitClassifier, accuracy, train_classifier
from dmptools.nets.classifier import predict


@pytest.fixture(autouse=True)
def two_threads():
    """Same thread count on every machine (results and timings), restored afterwards."""
    previous = torch.get_num_threads()
    torch.set_num_threads(2)
    yield
    torch.set_num_threads(previous)


@pytest.fixture(scope="module")
def digits():
    return generate_digits(DigitSettings(n_per_digit=150, seed=1))  # 1050 train, 450 held out, ~2 s


def test_shapes():
    model = DigitClassifier().eval()
    x = torch.rand(3, 1, 40, 40)
    assert model.features(x).shape == (3, 20, 7, 7)
    logp = model(x[:, 0])  # (B, H, W) accepted too
    assert logp.shape == (3, 10)
    torch.testing.assert_close(logp.exp().sum(1), torch.ones(3))
    assert DigitClassifier(28).features(torch.rand(2, 1, 28, 28)).shape == (2, 20, 4, 4)
    assert model(x).shape == DigitClassifier((40, 56))(torch.rand(3, 40, 56)).shape
    with pytest.raises(ValueError):
        DigitClassifier(12)


def test_same_seed_same_weights(digits):
    x, y = digits.images[:200], digits.labels[:200]
    a, b = (train_classifier(x, y, epochs=2, seed=3) for _ in range(2))
    c = train_classifier(x, y, epochs=2, seed=4)
    for name, w in a.state_dict().items():
        assert torch.equal(w, b.state_dict()[name]), name
    assert not torch.equal(a.features[0].weight, c.features[0].weight)


def test_classifies_held_out_digits(digits):
    train, held_out = digits.split == 0, digits.split != 0
    losses = []
    # a larger step than section 2.5.2's lr 0.01 / momentum 0.5, which is tuned for 60000 MNIST
    # images (940 steps an epoch) and needs ~60 epochs here, 17 steps each
    model = train_classifier(digits.images[train], digits.labels[train], epochs=20, lr=0.05, momentum=0.9, seed=0,
                             progress=lambda epoch, loss: losses.append(loss))
    assert len(losses) == 20 and losses[-1] < 0.5 * losses[0]
    assert not model.training
    acc = accuracy(model, digits.images[held_out], digits.labels[held_out])
    assert acc >= 0.95, f"held-out accuracy {acc:.3f}"
    # predict: the argmax of each image whatever the batching, and what accuracy counts
    with torch.no_grad():
        expected = model(torch.as_tensor(digits.images[held_out][:40])).argmax(1).numpy()
    model.train()
    assert (predict(model, digits.images[held_out][:40], batch_size=7) == expected).all() and model.training
    assert acc == (predict(model, digits.images[held_out]) == digits.labels[held_out]).mean()
    assert predict(model, digits.images[:0]).shape == (0,)


def test_rejects_bad_input(digits):
    with pytest.raises(ValueError):
        train_classifier(digits.images[:10], digits.labels[:9], epochs=1)
    with pytest.raises(ValueError):
        train_classifier(digits.images[:10, 0], digits.labels[:10], epochs=1)
    with pytest.raises(ValueError):
        train_classifier(digits.images[:10], digits.labels[:10] + 10, epochs=1)
    with pytest.raises(ValueError, match="expected images"):
        predict(DigitClassifier(), digits.images[0])

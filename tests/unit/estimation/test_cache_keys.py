"""Finished simulations are kept per configuration and per version of the model's code."""

from vtcd.estimation.forward import model_fingerprint


def _tree(root, contact_source):
    (root / "contact").mkdir(parents=True)
    (root / "estimation").mkdir()
    (root / "contact" / "wheelrail.py").write_text(contact_source)
    (root / "estimation" / "api.py").write_text("x = 1\n")
    return root


def test_the_fingerprint_follows_the_model_code_and_not_the_estimators(tmp_path):
    a = model_fingerprint(_tree(tmp_path / "a", "k = 1\n"))
    assert model_fingerprint(_tree(tmp_path / "b", "k = 1\n")) == a
    assert model_fingerprint(_tree(tmp_path / "c", "k = 2\n")) != a
    d = _tree(tmp_path / "d", "k = 1\n")
    (d / "estimation" / "api.py").write_text("x = 2\n")   # an estimator's code: same model
    assert model_fingerprint(d) == a


def test_a_forward_models_cache_key_holds_the_fingerprint_and_the_configuration():
    from vtcd.config import RunConfig
    from vtcd.estimation.forward import Forward

    cfg = RunConfig()
    key = Forward(None, cfg).cache_key
    assert key.startswith(model_fingerprint() + "|") and key.endswith(cfg.to_toml())
    assert Forward(None, cfg.replace(random=())).cache_key != key

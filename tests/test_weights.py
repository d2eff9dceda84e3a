import numpy as np

from gprcli.model.checkpoint import load_checkpoint
from gprcli.pipeline import DEFAULT_WEIGHTS, Estimator
from gprcli.registration import Registration

EXAMPLES = DEFAULT_WEIGHTS.parents[2] / "examples"


def test_shipped_weights_load_strictly_and_predict():
    model, config, extra = load_checkpoint(DEFAULT_WEIGHTS)
    assert config.backbone == "efficientnet-lite0" and config.query_init == "column"
    assert DEFAULT_WEIGHTS.stat().st_size < 30e6
    assert extra["step"] > 0 and "data" in extra
    estimator = Estimator("gprnet")
    a = estimator.read(EXAMPLES / "pair1" / "a.jpg")
    b = estimator.read(EXAMPLES / "pair1" / "b.jpg")
    estimate = estimator.estimate(a, b)
    pred = estimate.prediction
    assert pred.floor_v.shape == (2, config.num_queries)
    assert np.isfinite(pred.floor_v).all() and (pred.floor_v > 0).all() and (pred.ceiling_v < 0).all()
    assert isinstance(estimate.registration, Registration)

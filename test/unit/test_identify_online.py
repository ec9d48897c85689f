"""Online identification (sensorless_speed.identify.online): the window of samples, its fits
in the background, the model handed to the estimators.

The IPM recording (salient, PWM, dead time, noise: what test_identify.py identifies
offline) fed in the batches a live node sees; every fit must equal the offline
identification of the same window (one code), the window must hold exactly the last
``window_s`` seconds whatever the batch sizes, a fit on an executor must give what the
synchronous one gives, the params file written must read back as the model, and
``hybrid`` handed the identified model mid-run must not jump (issue 37: 0.5 %).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from records import foc_record
from sensorless_speed.config import load_params_file
from sensorless_speed.estimators import make_estimator
from sensorless_speed.identify import IdentifyOptions, identify_recording
from sensorless_speed.identify.online import OnlineIdentifier, OnlineOptions
from sensorless_speed.identify.params_file import params_text
from sensorless_speed.params import EstimatorParams, MotorParams, ParameterError


@pytest.fixture(scope="module")
def ipm():
    s, _motor, plant, _drive, _, _fs = foc_record("foc_idle_load_step_ipm")
    return s, plant


def _feed(ident, s, batch):
    for k in range(0, len(s.t), batch):
        ident.add(s.t[k : k + batch], s.i_ab[k : k + batch], s.v_ab[k : k + batch])
        ident.poll()


def test_the_window_holds_the_last_seconds_whatever_the_batches(ipm):
    s, _ = ipm
    given = MotorParams(n_p=3)
    for batch in (1, 7, 50, 4000):
        ident = OnlineIdentifier(given, OnlineOptions(window_s=1.0, period_s=100.0, min_span_s=0.5))
        for k in range(0, len(s.t), batch):
            ident.add(s.t[k : k + batch], s.i_ab[k : k + batch], s.v_ab[k : k + batch])
        last = s.t[-1]
        inside = s.t >= last - 1.0
        assert ident.samples == int(inside.sum()), batch
        assert ident.span == pytest.approx(s.t[inside][-1] - s.t[inside][0])


def test_each_fit_is_the_offline_identification_of_its_window(ipm):
    """Fits of a window of at most 3 s, due every 1.5 s from 2 s on, over the 3.5-s
    recording in batches of 50: the newest one equals identify_recording on the same
    samples, and the model carries its lambda_m (within 2 % of the truth)."""
    s, plant = ipm
    given = MotorParams(n_p=plant.n_p, scaling=plant.scaling)
    ident = OnlineIdentifier(given, OnlineOptions(window_s=3.0, period_s=1.5, min_span_s=2.0))
    _feed(ident, s, 50)
    assert ident.fits >= 1 and ident.result is not None, ident.failure
    t0, t1 = ident.result_window
    assert 2.0 <= t1 - t0 <= 3.0 + 1e-9
    sel = (s.t >= t0) & (s.t <= t1)
    drift = IdentifyOptions(drift=ident.options.drift)
    offline = identify_recording(s.t[sel], s.i_ab[sel], s.v_ab[sel], plant.n_p, options=drift)
    assert ident.result.values == offline.values
    m = ident.model()
    assert m.n_p == plant.n_p and m.scaling == plant.scaling
    assert abs(m.lambda_m / plant.lambda_m - 1) < 0.02
    summary = ident.summary()
    assert summary["lambda_m"] == m.lambda_m and summary["lambda_m_std_error"] > 0


def test_a_fit_on_an_executor_gives_the_synchronous_result(ipm):
    s, plant = ipm
    given = MotorParams(n_p=plant.n_p)
    opts = OnlineOptions(window_s=3.5, period_s=100.0, min_span_s=3.4)
    sync = OnlineIdentifier(given, opts)
    _feed(sync, s, 200)
    with ThreadPoolExecutor(max_workers=1) as pool:
        bg = OnlineIdentifier(given, opts, executor=pool)
        _feed(bg, s, 200)
        assert bg.busy or bg.fits == 1  # started, perhaps finished
        while bg.busy:
            bg._pending.result()  # the test waits; a node polls from its timer
            bg.poll()
    assert bg.fits == sync.fits == 1
    assert bg.result.values == sync.result.values


def test_the_params_file_reads_back_as_the_model(ipm, tmp_path):
    s, plant = ipm
    given = MotorParams(n_p=plant.n_p, scaling=plant.scaling)
    ident = OnlineIdentifier(given, OnlineOptions(window_s=3.5, period_s=100.0, min_span_s=3.4))
    _feed(ident, s, 500)
    path = tmp_path / "m.yaml"
    path.write_text(params_text(ident.result, plant.n_p, plant.scaling, ["online"]))
    section = load_params_file(path, "speed_estimator")
    read = MotorParams.from_mapping(section["motor"])
    m = ident.model()
    for key in ("lambda_m", "R", "L", "Ld", "Lq"):
        assert getattr(read, key) == pytest.approx(getattr(m, key), rel=1e-5), key


def test_a_window_that_identifies_nothing_says_why(ipm):
    s, plant = ipm
    ident = OnlineIdentifier(
        MotorParams(n_p=plant.n_p), OnlineOptions(window_s=0.3, period_s=100.0, min_span_s=0.2)
    )
    idle = s.t < 0.3  # the start-up, at no load: too little of anything
    _feed_sel = (s.t[idle], s.i_ab[idle], s.v_ab[idle])
    ident.add(*_feed_sel)
    ident.poll()
    assert ident.fits == 1
    assert ident.result is None and ident.failure
    assert ident.model() == ident.configured


def test_hybrid_takes_the_identified_model_without_a_jump(ipm):
    """hybrid given only n_p (Table 1's defaults: a model it cannot trust, so frequency's
    estimate), handed the identified model at 2.5 s: its estimate moves by less than
    0.5 % across the hand-over (issue 37's bound) and it goes on with the new model."""
    s, plant = ipm
    given = MotorParams(n_p=plant.n_p, scaling=plant.scaling)
    ident = OnlineIdentifier(given, OnlineOptions(window_s=2.5, period_s=100.0, min_span_s=2.4))
    e = make_estimator(given, EstimatorParams(method="hybrid"))
    cut = np.searchsorted(s.t, 2.5)
    e.update(s.t[:cut], s.i_ab[:cut], s.v_ab[:cut])
    ident.add(s.t[:cut], s.i_ab[:cut], s.v_ab[:cut])
    ident.poll()
    before = e.omega_hat
    e.set_motor(ident.model())
    r = e.update(s.t[cut : cut + 40], s.i_ab[cut : cut + 40], s.v_ab[cut : cut + 40])
    assert e.motor == ident.model()
    assert np.max(np.abs(r.omega_hat - before)) < 0.005 * abs(before)
    with pytest.raises(ParameterError, match="n_p"):
        e.set_motor(MotorParams(n_p=plant.n_p + 1))


def test_bad_options_are_refused():
    with pytest.raises(ParameterError, match=r"identify\.window_s"):
        OnlineOptions(window_s=0.0)
    with pytest.raises(ParameterError, match="exceeds"):
        OnlineOptions(window_s=1.0, min_span_s=2.0)

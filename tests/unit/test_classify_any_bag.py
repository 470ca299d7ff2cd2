"""``rotor-monitor classify`` on the bags a run leaves: a recorded lockstep run (resends, a foreign
publisher's out-of-grid and negative stamps, a second run after a restart) cut at 30, 50 and 75 %
of its size and recovered gives a class, with the air gap taken from the bag's parameters; the cut
bag itself is refused with the recovery command (issue 13, point 3)."""

from __future__ import annotations

import json
import os

import pytest
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_monitor.cli import main as twin_cli
from rotor_monitor.motion.series_files import load_series
from rotor_monitor.record.bag_recovery import recover_bag
from rotor_monitor.record.topic_recorder import TWIN_TOPICS, TopicRecorder, twin_bag_writer
from rotor_sim.model.params import to_ros_yaml
from rotor_sim.model.presets import preset
from rotor_sim.ros.messages import stamp_from_ns, state_msgs
from rotor_sim.ros.topics import period_ns
from support.twin_bags import T0, cdr

P = preset("off")  # rubbing: the rub fraction needs the air gap
N = 3000


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """A recorded run as the monitor writes it: 3 s of the `off` preset, each sample once and every
    50th resent, a foreign publisher's stamps the recorder sets aside, then 200 samples of a restart."""
    path = tmp_path_factory.mktemp("bags") / "bag"
    t_ns = period_ns(P.controller.rate_hz)
    rec = TopicRecorder(twin_bag_writer(path, P, to_ros_yaml(P), source="test", chunk_size=16384), t_ns)
    for topic, typ in TWIN_TOPICS.items():
        rec.add_topic(topic, typ)
    s = simulate_sampled(P, n_periods=N).state
    phase = P.rotor.spin_speed_rad_s * P.control_period_s
    t = T0

    def send(k, stamp_ns, state):
        nonlocal t
        t += 1000
        msgs = state_msgs(stamp_from_ns(stamp_ns), *state, phase * k, P.rotor.spin_speed_rad_s, 0.0, 0.0)
        for topic, m in msgs.items():
            rec.on_message(topic, cdr(m), t)

    for k in range(N + 1):
        send(k, k * t_ns, s[k])
        if k % 50 == 0:
            send(k, k * t_ns, s[k])  # a lockstep resend
        if k % 97 == 0:
            send(k, k * t_ns + 1, s[k])  # a foreign publisher, off the grid
    for k in range(200):  # a restarted simulator: time back to 0, a shorter run
        send(k, k * t_ns, s[k])
    rec.close()
    return path


def test_the_whole_bag_classifies_with_its_own_air_gap(bag, capsys):
    series = load_series(bag)
    assert series.air_gap_m == P.amb.air_gap_m and len(series.t) == N + 1  # the longest run, once per stamp
    assert twin_cli.main(["classify", str(bag), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["class"] in ("quasi-periodic", "chaotic") and out["rub_fraction"] > 0  # `off` rubs (PINNED)


@pytest.mark.parametrize("cut", [0.30, 0.50, 0.75])
def test_a_cut_bag_is_refused_with_the_fix_and_classifies_once_recovered(bag, tmp_path, capsys, cut):
    cut_bag = tmp_path / "cut"
    cut_bag.mkdir()
    for f in bag.iterdir():
        data = f.read_bytes()
        (cut_bag / f.name).write_bytes(data[:int(len(data) * cut)] if f.suffix == ".mcap" else data)
    assert twin_cli.main(["classify", str(cut_bag)]) == 2
    err = capsys.readouterr().err
    assert "complete chunks" in err and f"rotor-twin bag recover {cut_bag}" in err
    recovered = tmp_path / "recovered"
    recover_bag(cut_bag, recovered)
    assert twin_cli.main(["classify", str(recovered), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["class"] and out["rub_fraction"] is not None  # the air gap came with the recovered bag
    assert os.path.getsize(next(recovered.glob("*.mcap"))) > 0

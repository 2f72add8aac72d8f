"""The lidar service's replay backend feeds a recording's real scans (a CARMEN log) as a live sensor."""
from __future__ import annotations

import threading
import time

import numpy as np

from antnav.messages import Scan
from antnav.importers.cli import import_carmen
from antnav.services.lidar.service import LidarService
from antnav.services.runtime import MemoryBus, ServiceConfig


def test_replay_backend_publishes_the_logged_scans_with_their_spacing(shared_data, tmp_path):
    mcap = tmp_path / "orebro.mcap"
    import_carmen(str(shared_data / "carmen" / "orebro-corrected.log.gz"), str(mcap), robot="orebro")
    bus = MemoryBus()
    got: list[tuple[float, Scan]] = []
    bus.transport().subscribe("antnav/r/scan", lambda _k, p: got.append((time.monotonic(), Scan.decode(p))))
    cfg = ServiceConfig(service="lidar", robot="r", params={"backend": "replay", "file": str(mcap), "rate": 20.0})
    svc = LidarService(cfg, bus.transport())
    thread = threading.Thread(target=svc.run, daemon=True)
    t0 = time.time_ns()
    thread.start()
    deadline = time.monotonic() + 120
    while len(got) < 237 and time.monotonic() < deadline:
        time.sleep(0.05)
    svc.stop()
    thread.join(timeout=5)
    assert len(got) == 237  # every FLASER line of the log
    scans = [s for _t, s in got]
    assert [s.seq for s in scans] == list(range(237))
    assert all(s.stamp >= t0 for s in scans)  # re-stamped as a live sensor
    assert scans[0].ranges.shape == (181,) and np.isinf(np.concatenate([s.ranges for s in scans])).any()
    # the log's spacing (0.2 s between scans, file order) at 20x: about 10 ms apart
    gaps = np.diff([t for t, _s in got])
    assert 0.005 < np.median(gaps) < 0.03

"""DataFlash (.bin) reader on logs written by our minimal writer, read through pymavlink."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ground.dataflash_writer import DataFlashWriter
from ground.readers import detect_format, read_log


def _write_bin(path, n=200, with_att=True):
    with DataFlashWriter(path) as w:
        w.define("MSG", "QZ", "TimeUS,Message")
        w.define("MODE", "QMBB", "TimeUS,Mode,ModeNum,Rsn")
        w.define("EV", "QB", "TimeUS,Id")
        w.define("ATT", "QccccCC", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw")  # centidegrees, as ArduCopter
        w.define("RATE", "Qfffffffff", "TimeUS,RDes,R,ROut,PDes,P,POut,YDes,Y,YOut")
        w.define("CTUN", "Qffff", "TimeUS,ThI,ThO,ThH,Alt")
        w.define("IMU", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ")
        w.define("XKF1", "QBffffff", "TimeUS,C,VN,VE,VD,PN,PE,PD")
        w.define("RCIN", "QHHHH", "TimeUS,C1,C2,C3,C4")
        w.write("MSG", TimeUS=0, Message="ArduCopter V4.5.0")
        w.write("MODE", TimeUS=1000, Mode=0, ModeNum=0, Rsn=1)  # STABILIZE
        w.write("EV", TimeUS=500_000, Id=10)
        for k in range(n):
            t = 1_000_000 + 10_000 * k
            if with_att:
                w.write("ATT", TimeUS=t, DesRoll=10.0, Roll=9.5, DesPitch=-5.0, Pitch=-4.5, DesYaw=350.0, Yaw=350.0)
                w.write("RATE", TimeUS=t, RDes=0, R=30.0, ROut=0, PDes=0, P=-15.0, POut=0, YDes=45.0, Y=40.0, YOut=0)
                w.write("CTUN", TimeUS=t, ThI=0.5, ThO=0.42, ThH=0.4, Alt=2.0)
            for inst in (0, 1):
                w.write("IMU", TimeUS=t, I=inst, GyrX=0.5 + inst, GyrY=0.0, GyrZ=0.0, AccX=0.0, AccY=0.0, AccZ=-9.81)
            w.write("XKF1", TimeUS=t, C=0, VN=1.0, VE=-1.0, VD=0.0, PN=0.01 * k, PE=0.0, PD=-2.0)
            w.write("RCIN", TimeUS=t, C1=1750, C2=1500, C3=1300, C4=1500)
            if k == n // 2:
                w.write("MODE", TimeUS=t, Mode=2, ModeNum=2, Rsn=1)  # ALT_HOLD
        w.write("EV", TimeUS=1_000_000 + 10_000 * n, Id=11)


def test_dataflash_signals_units_modes(tmp_path):
    p = tmp_path / "flight.bin"
    _write_bin(p)
    assert detect_format(p) == "dataflash"
    log = read_log(p)
    assert log.meta["reader"] == "dataflash"
    assert math.degrees(log.series["roll_rad"].v[0]) == pytest.approx(9.5)
    assert math.degrees(log.series["roll_ref_rad"].v[0]) == pytest.approx(10.0)
    assert math.degrees(log.series["pitch_ref_rad"].v[0]) == pytest.approx(-5.0)
    assert math.degrees(log.series["yaw_rad"].v[0]) == pytest.approx(-10.0)  # 350° heading, wrapped
    assert math.degrees(log.series["p_rad_s"].v[0]) == pytest.approx(30.0)  # RATE wins over IMU gyro
    assert math.degrees(log.series["yaw_rate_ref_rad_s"].v[0]) == pytest.approx(45.0)
    assert log.series["thrust_ref_norm"].v[0] == pytest.approx(0.42)
    assert log.series["fz_frd_m_s2"].v[0] == pytest.approx(-9.81, abs=1e-5)
    assert len(log.series["fz_frd_m_s2"].t_s) == 200  # IMU instance 0 only
    np.testing.assert_allclose(log.series["x_ned_m"].v, 0.01 * np.arange(200), atol=1e-6)
    np.testing.assert_allclose(log.series["roll_rad"].t_s[:2], [1.0, 1.01])
    modes = [(s.mode, s.armed) for s in log.segments]
    assert modes[:3] == [("STABILIZE", False), ("STABILIZE", True), ("ALT_HOLD", True)]
    assert modes[-1] == ("ALT_HOLD", False)
    assert log.segments[2].t_start_s == pytest.approx(2.0)


def test_dataflash_rcin_fallback_and_missing(tmp_path):
    p = tmp_path / "rc.bin"
    _write_bin(p, n=20, with_att=False)
    log = read_log(p)
    assert math.degrees(log.series["roll_ref_rad"].v[0]) == pytest.approx(15.0)  # half right of 30°
    assert log.series["thrust_ref_norm"].v[0] == pytest.approx(0.3)
    assert log.meta["found"]["roll_ref_rad"] == "RCIN.C1 (stick map)"
    assert "roll_rad" in log.meta["missing"] and "pitch_rad" in log.meta["missing"]
    assert log.has("p_rad_s") and log.meta["found"]["p_rad_s"] == "IMU.GyrX"

"""Device emulator: a simulated bench controller that speaks firmware_proto byte for byte.

Pure models, stepped by the caller (no I/O, no clocks; randomness only from the generators
they are given), shared by this Python emulator and the simavr virtual board:

- `Plant(rig, truth_geometry, rng)` (plant.py): actuators with speed and stroke limits and the
  on-device length controller; the true pose by forward kinematics of a true geometry that
  may differ from the rig's nominal one. `.set_targets(mm)`, `.step(dt_s, drive=None)`,
  `.step_many(dts_s)`, `.state` (PlantState: pose, pose_dot, pose_ddot, lengths_mm, ...).
- `ImuModel(rig, imu_index, rng, noise)` (imu_model.py): MPU-9250 registers,
  `.read(plant_state, dt_s) -> int16[6]`; `ImuBank` reads all IMUs of a block at once.
- `PotModel(rig, rng)` (pot_model.py): `.read(lengths_mm) -> uint16[3]`.
- `SampleScheduler` (timing.py): sample start times, work-mode cost, overruns.
- `ByteFaults`, `FaultConfig` (faults.py): fault injection.

The imperative parts: `EmulatedDevice` (device.py), the firmware's command handling around
those models (PING, GET_INFO, CONFIGURE, START/STOP, GET_STATUS, SET_TARGETS with ACK/NACK;
the work modes of Table 2 with what each row reads and ONBOARD results for rows 5-7
(onboard_work.py); the watchdog; SIM_TRUTH; the faults), behind the *device endpoint*
interface; `PtyLink` (pty.py) puts any endpoint behind a real pseudo-terminal; `options.py`
builds an `EmulatorConfig` from command-line flags.
"""

from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig
from hil.devices.emulator.faults import ByteFaults, FaultConfig
from hil.devices.emulator.imu_model import ImuBank, ImuModel, ImuNoise
from hil.devices.emulator.plant import Plant, PlantState, truth_geometry
from hil.devices.emulator.pot_model import PotModel, PotNoise
from hil.devices.emulator.timing import SampleScheduler

__all__ = [
    "ByteFaults", "EmulatedDevice", "EmulatorConfig", "FaultConfig", "ImuBank", "ImuModel", "ImuNoise",
    "Plant", "PlantState", "PotModel", "PotNoise", "SampleScheduler", "truth_geometry",
]

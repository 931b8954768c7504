"""The simavr virtual board: the unmodified firmware .elf on a simulated ATmega2560, in lockstep
with the emulator's plant and sensor models.

`VirtualBoard(rig, firmware)` is a *device endpoint* with the interface of
`hil.devices.emulator.device.EmulatedDevice` (`receive`, `advance`, `next_event_us`, `note_tx_skipped`,
`disconnected`, `now_us`), so `hil.devices.emulator.pty.PtyLink` puts it behind a pseudo-terminal and the
harness reaches it exactly as it reaches an Arduino:

    board = VirtualBoard(rig, "firmware_proto/firmware/build/firmware.elf")
    with PtyLink(board) as link:          # link.path is the serial port
        ...

Lockstep (one plant model, the Python one): the CPU runs in slices of `slice_us`; before each
slice the board reads the motor outputs the firmware set (OCR4A/B/C duty and the PORTC direction
bits: simavr 1.6 makes no pin edges for phase-correct PWM), and after it steps `Plant` over the
slice with that drive and writes the new potentiometer counts (`PotModel`) into the ADC inputs.
The accelerometer/gyro registers (`ImuModel`) are filled when the firmware starts a burst read
of an MPU-9250 (a callback from the C side), from the plant state of the last slice boundary;
so the sensor model runs once per read, not once per slice.

The C side (firmware_proto/vboard/vboard.c, loaded with ctypes) emulates the TWI slaves and
works around the simavr 1.6 defects listed there. One it cannot fix: simavr ignores TWBR and
clocks every I2C bit in 1 µs, faster than the firmware's 400 kHz. The board counts every START,
STOP and byte on the bus and the CPU time simavr spent waiting, so `i2c_timing()` gives both the
simulated and the real (400 kHz) bus time; `hil bench firmware` reports rates corrected by it.

The board forwards exactly the bytes the firmware sends; it adds no SIM_TRUTH frames (that would
break the firmware's sequence numbers). The truth of every slice is kept in `truth` when
`keep_truth` is set.

Link faults act at the board's UART, with the emulator's own `ByteFaults` and the same
`FaultConfig` fields: TX drop/corruption on the frames the firmware's UART emits, RX
drop/corruption on the bytes the host sends before the firmware's UART sees them, and a
disconnect at a device time. With `keep_sent` the frames are also kept as the firmware sent them,
before TX faults, in `sent_frames`. The device-internal faults (a dead IMU, a stall, a reboot)
belong to the emulator's firmware model and are refused here.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil.devices.emulator.faults import ByteFaults, FaultConfig
from hil.devices.emulator.imu_model import ImuModel
from hil.devices.emulator.plant import Plant, truth_geometry
from hil.devices.emulator.pot_model import PotModel
from hil.core.kinematics import DEFAULT_KIND
from hil.errors import HilError

REPO_ROOT = Path(__file__).resolve().parents[2]
LIBRARY_PATH = REPO_ROOT / "firmware_proto" / "vboard" / "libvboard.so"
DEFAULT_FIRMWARE = REPO_ROOT / "firmware_proto" / "firmware" / "build" / "firmware.elf"
TCA9548A_FIRMWARE = REPO_ROOT / "firmware_proto" / "firmware" / "build" / "firmware-tca9548a.elf"
# The committed rig_config.h, which build/ is built from, is the registry's DEFAULT_KIND's (the
# paper's bench, gen_rig_config's default rig).

CPU_HZ = 16_000_000
CYCLES_PER_US = CPU_HZ // 1_000_000
# What libvboard wires (vboard.h): a rig uses the first len(rig.imus) IMUs and
# len(rig.actuators) potentiometers and motor channels of these.
BOARD_IMU_SLOTS = 8
BOARD_MOTOR_SLOTS = 6
SELECT_AD0 = 0
SELECT_TCA9548A = 1
CPU_DONE, CPU_CRASHED = 6, 7
# A temperature register value for 25 °C (MPU-9250: T = raw / 333.87 + 21).
TEMPERATURE_25C_RAW = 1335

# Real I2C fast-mode timing (400 kHz, the firmware's TWBR = 12): one bit is 2.5 µs; a byte
# with its acknowledge is 9 bits; a START (or repeated START) and a STOP take about one bit.
I2C_BIT_US = 2.5
I2C_BITS_PER_BYTE = 9
I2C_BITS_PER_CONDITION = 1


# A leg slower than this (mm/s) with zero drive counts as resting: over a 2 ms slice it moves
# less than 1e-9 mm.
RESTING_RATE_MM_S = 5e-7


class VirtualBoardError(HilError):
    """The virtual board could not be built, loaded or run."""


class _I2cStats(ctypes.Structure):
    _fields_ = [
        ("starts", ctypes.c_uint64),
        ("stops", ctypes.c_uint64),
        ("address_bytes", ctypes.c_uint64),
        ("address_nacks", ctypes.c_uint64),
        ("written_bytes", ctypes.c_uint64),
        ("read_bytes", ctypes.c_uint64),
        ("collisions", ctypes.c_uint64),
        ("simulated_wait_cycles", ctypes.c_uint64),
        ("imu_reads", ctypes.c_uint64 * BOARD_IMU_SLOTS),
    ]


ADC_BITS = 10  # the ATmega2560's converter; rigs above it are oversampled by their firmware
# The converter's noise at each conversion, rms in 10-bit LSBs, on the analog inputs of oversampled
# rigs: AVR121's oversampling needs about 1 LSB of it (a real pot's wiper and the Mega's ADC give
# that; 0.5 rms swings beyond +-1 LSB); without it every conversion of a reading returns the same
# code and the readings keep 10-bit steps (tests/firmware/test_pots_oversampling.py).
ADC_NOISE_LSB = 0.5

_IMU_READ_CALLBACK = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int)
_lib = None


def load_library(path: Path = LIBRARY_PATH):
    """The ctypes handle of libvboard.so (built by `make -C firmware_proto/vboard`)."""
    global _lib
    if _lib is not None:
        return _lib
    if not path.exists():
        raise VirtualBoardError(f"{path}: virtual board library not built; run `make build` (or make -C {path.parent})")
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:
        raise VirtualBoardError(f"{path}: cannot load: {exc}") from exc
    vp, u8p = ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint8)
    lib.vboard_open.restype = vp
    lib.vboard_open.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_size_t]
    lib.vboard_close.argtypes = [vp]
    lib.vboard_run_cycles.restype = ctypes.c_int
    lib.vboard_run_cycles.argtypes = [vp, ctypes.c_uint64]
    lib.vboard_cycle.restype = ctypes.c_uint64
    lib.vboard_cycle.argtypes = [vp]
    lib.vboard_uart_read.restype = ctypes.c_size_t
    lib.vboard_uart_read.argtypes = [vp, ctypes.c_char_p, ctypes.c_size_t]
    lib.vboard_uart_write.restype = ctypes.c_size_t
    lib.vboard_uart_write.argtypes = [vp, ctypes.c_char_p, ctypes.c_size_t]
    lib.vboard_uart_dropped.restype = ctypes.c_uint64
    lib.vboard_uart_dropped.argtypes = [vp]
    lib.vboard_set_pot_raw.argtypes = [vp, ctypes.c_int, ctypes.c_uint16]
    lib.vboard_set_pot_analog.argtypes = [vp, ctypes.c_int, ctypes.c_double]
    lib.vboard_set_adc_noise.argtypes = [vp, ctypes.c_double, ctypes.c_uint64]
    lib.vboard_set_imu.argtypes = [vp, ctypes.c_int, ctypes.POINTER(ctypes.c_int16), ctypes.c_int16]
    lib.vboard_set_imu_present.argtypes = [vp, ctypes.c_int, ctypes.c_int]
    lib.vboard_set_real_bus_timing.argtypes = [vp, ctypes.c_int]
    lib.vboard_set_imu_read_callback.argtypes = [vp, _IMU_READ_CALLBACK, vp]
    lib.vboard_imu_register.restype = ctypes.c_uint8
    lib.vboard_imu_register.argtypes = [vp, ctypes.c_int, ctypes.c_uint8]
    lib.vboard_get_motors.argtypes = [vp, ctypes.POINTER(ctypes.c_uint16), u8p]
    lib.vboard_get_i2c_stats.argtypes = [vp, ctypes.POINTER(_I2cStats)]
    lib.vboard_read_data.restype = ctypes.c_uint8
    lib.vboard_read_data.argtypes = [vp, ctypes.c_uint16]
    lib.vboard_pc.restype = ctypes.c_uint32
    lib.vboard_pc.argtypes = [vp]
    _lib = lib
    return lib


@dataclass(frozen=True)
class I2cTiming:
    """Bus activity since boot, and what it costs in simavr and on a real 400 kHz bus."""

    starts: int
    stops: int
    bytes: int  # address and data bytes
    address_nacks: int
    collisions: int
    imu_reads: tuple[int, ...]
    simulated_wait_us: float  # CPU time simavr made the firmware wait for TWI operations
    real_bus_us: float  # the same traffic on a 400 kHz bus

    @property
    def extra_us(self) -> float:
        """How much longer the firmware would wait on real hardware."""
        return self.real_bus_us - self.simulated_wait_us


def duty_to_drive(duty: int, retract: bool) -> int:
    """Inverse of the firmware's |drive| → OCR duty map (duty = 2 |d| + |d| div 64, 255 at 127): round(duty · 127 / 255)."""
    magnitude = min(127, int(round(min(int(duty), 255) * 127 / 255)))
    return -magnitude if retract else magnitude


def firmware_for_rig(rig) -> Path:
    """The firmware image built for `rig`: the committed configuration's (the planar 3-RPR)
    in build/ for a planar rig, another kind's in build/RIG/ (`make -C firmware_proto/firmware
    RIG=name`)."""
    if rig.mechanism.kind == DEFAULT_KIND:
        return DEFAULT_FIRMWARE
    stem = Path(rig.source_path).stem if getattr(rig, "source_path", None) else rig.rig_id
    return DEFAULT_FIRMWARE.parent / stem / DEFAULT_FIRMWARE.name


class VirtualBoard:
    """The firmware on simavr with the emulator's plant and sensors; a device endpoint."""

    def __init__(self, rig, firmware: str | Path | None = None, *, seed: int = 1, joint_error_mm: float = 0.5,
                 imu_noise=None, pot_noise=None, actuator=None, imu_select: str | None = None,
                 slice_us: float = 2000.0, keep_truth: bool = False, faults: FaultConfig | None = None,
                 keep_sent: bool = False, real_bus_timing: bool = False, adc_noise_lsb: float = ADC_NOISE_LSB):
        self.rig = rig
        self.n_imu, self.n_act = len(rig.imus), len(rig.actuators)
        if self.n_imu > BOARD_IMU_SLOTS or self.n_act > BOARD_MOTOR_SLOTS:
            raise VirtualBoardError(f"rig {rig.rig_id}: {self.n_imu} IMUs and {self.n_act} actuators; the board wires "
                                    f"at most {BOARD_IMU_SLOTS} and {BOARD_MOTOR_SLOTS}")
        self.firmware = Path(firmware) if firmware is not None else firmware_for_rig(rig)
        if imu_select is None:
            imu_select = "tca9548a" if "tca9548a" in self.firmware.name else "ad0"
        if imu_select not in ("ad0", "tca9548a"):
            raise VirtualBoardError(f"imu_select must be 'ad0' or 'tca9548a', not {imu_select!r}")
        if not self.firmware.exists():
            # the image of another kind's rig is built by name; anything else by `make build`
            hint = ("run `make build`" if firmware is not None or self.firmware == DEFAULT_FIRMWARE
                    else f"run `make -C firmware_proto/firmware RIG={self.firmware.parent.name}`")
            raise VirtualBoardError(f"{self.firmware}: firmware not found; {hint}")
        header = self.firmware.read_bytes()[:20]
        # ELF magic, and e_machine 83 (EM_AVR) at offset 18, little-endian
        if header[:4] != b"\x7fELF" or len(header) < 20 or int.from_bytes(header[18:20], "little") != 83:
            raise VirtualBoardError(f"{self.firmware}: not an AVR ELF image (build one with `make build`)")
        if slice_us <= 0:
            raise VirtualBoardError(f"slice_us must be positive, got {slice_us}")
        self.faults = faults if faults is not None else FaultConfig()
        unsupported = [name for name, value in (("imu_dead", self.faults.imu_dead), ("stall_at_s", self.faults.stall_at_s),
                                                ("reboot_at_s", self.faults.reboot_at_s)) if value is not None]
        if unsupported:
            raise VirtualBoardError(f"fault {', '.join(unsupported)}: the virtual board injects only link faults "
                                    "(rx/tx drop and corruption, disconnect_at_s); use the emulator for the others")
        self.imu_select = imu_select
        self.slice_us = float(slice_us)
        self._lib = load_library()
        error = ctypes.create_string_buffer(512)
        handle = self._lib.vboard_open(str(self.firmware).encode(), SELECT_TCA9548A if imu_select == "tca9548a"
                                       else SELECT_AD0, error, len(error))
        if not handle:
            raise VirtualBoardError(error.value.decode(errors="replace") or f"{self.firmware}: cannot load")
        self._board = ctypes.c_void_p(handle)
        # I2C at the bit rate the firmware set (TWBR) instead of simavr's fixed 1 µs bit, and UART
        # bytes of 10 bits (8N1) instead of simavr's 11 (vboard.h)
        self._lib.vboard_set_real_bus_timing(self._board, 1 if real_bus_timing else 0)

        # spawn(7) keeps the first five children of spawn(5): adding the fault streams changes no model
        seeds = np.random.SeedSequence(seed).spawn(8)
        self.truth_geometry = truth_geometry(rig, np.random.default_rng(seeds[0]), joint_error_mm)
        self.plant = Plant(rig, self.truth_geometry, np.random.default_rng(seeds[1]), actuator)
        imu_rngs = [np.random.default_rng(s) for s in seeds[2].spawn(len(rig.imus))]
        self.imus = [ImuModel(rig, i, imu_rngs[i], imu_noise) for i in range(len(rig.imus))]
        self.pots = PotModel(rig, np.random.default_rng(seeds[3]), pot_noise)
        # a rig read above the ADC's 10 bits (its firmware oversamples, pots.c): the pot model's
        # count becomes an analog level in 10-bit LSBs, converted with fresh noise each time
        self._pot_level_per_count = 2.0 ** (ADC_BITS - rig.actuators[0].adc_bits) if self._oversampled(rig) else None
        if self._pot_level_per_count is not None:
            noise_seed = int(seeds[7].generate_state(1, np.uint64)[0])
            self._lib.vboard_set_adc_noise(self._board, float(adc_noise_lsb), noise_seed)

        self.rx_faults = ByteFaults(np.random.default_rng(seeds[5]), self.faults.rx_drop_rate,
                                    self.faults.rx_corrupt_rate)
        self.tx_faults = ByteFaults(np.random.default_rng(seeds[6]), self.faults.tx_drop_rate,
                                    self.faults.tx_corrupt_rate)
        self.disconnected = False
        self.keep_sent = keep_sent
        self.sent_frames: list[bytes] = []  # what the firmware's UART emitted, before TX faults
        self.keep_truth = keep_truth
        self.truth: list[tuple[float, np.ndarray, np.ndarray]] = []  # (t_us, pose, lengths_mm)
        self.tx_skipped_by_link = 0
        self._rx_buffer = ctypes.create_string_buffer(65536)
        self._partial = b""
        self._imu_buffer = (ctypes.c_int16 * 6)()
        self._duty = (ctypes.c_uint16 * BOARD_MOTOR_SLOTS)()
        self._direction = ctypes.c_uint8()
        self._imu_read_us = [0.0] * self.n_imu
        self._imu_error: BaseException | None = None
        self._callback = _IMU_READ_CALLBACK(self._on_imu_read)  # referenced for the library's lifetime
        self._lib.vboard_set_imu_read_callback(self._board, self._callback, None)
        self._write_pots()
        for i in range(self.n_imu):
            self._write_imu(i, 0.0)
        for i in range(self.n_imu, BOARD_IMU_SLOTS):  # sockets this rig leaves empty
            self._lib.vboard_set_imu_present(self._board, i, 0)

    # --- endpoint interface ----------------------------------------------------------

    @property
    def now_us(self) -> float:
        """Device time since power-on, µs (the CPU cycle counter / 16)."""
        return self._lib.vboard_cycle(self._board) / CYCLES_PER_US

    def receive(self, data: bytes) -> None:
        if self.disconnected:
            return
        data = self.rx_faults.apply(bytes(data))
        while data:
            n = self._lib.vboard_uart_write(self._board, data, len(data))
            if n == 0:
                # the 64 KiB queue toward the firmware is full: let the CPU drain it
                self._run_slice(self.slice_us)
                continue
            data = data[n:]

    def next_event_us(self) -> float:
        return self.now_us + self.slice_us

    def note_tx_skipped(self, n: int = 1) -> None:
        self.tx_skipped_by_link += n

    def advance(self, until_us: float) -> list[bytes]:
        """Run the CPU (in lockstep slices) up to device time `until_us`; return whole frames sent
        (after TX faults). At the disconnect time the board returns what was sent so far and goes away."""
        if self.disconnected:
            return []
        disconnect_us = None if self.faults.disconnect_at_s is None else self.faults.disconnect_at_s * 1e6
        if disconnect_us is not None and until_us >= disconnect_us:
            until_us = disconnect_us
            self.disconnected = True
        self._run_until(until_us)
        return self._take_frames()

    def advance_raw(self, until_us: float) -> bytes:
        """As `advance`, for a firmware streaming text (the paper profile, docs/firmware.md): every
        byte its UART sent, unframed, without link faults."""
        self._run_until(until_us)
        data = self._partial + self._take_bytes()
        self._partial = b""
        return data

    def _run_until(self, until_us: float) -> None:
        while True:
            remaining = until_us - self.now_us
            if remaining < 1.0 / CYCLES_PER_US:
                break
            self._run_slice(min(self.slice_us, remaining))

    # --- lockstep --------------------------------------------------------------------

    def motor_drive(self) -> list[int]:
        """The drive (-127..127) the firmware's PWM outputs currently command."""
        self._lib.vboard_get_motors(self._board, self._duty, ctypes.byref(self._direction))
        bits = self._direction.value
        return [duty_to_drive(self._duty[k], bool(bits >> k & 1)) for k in range(self.n_act)]

    def _run_slice(self, dt_us: float) -> None:
        drive = self.motor_drive()
        state = self._lib.vboard_run_cycles(self._board, max(1, int(round(dt_us * CYCLES_PER_US))))
        if state in (CPU_DONE, CPU_CRASHED):
            self.disconnected = True
            raise VirtualBoardError(f"{self.firmware}: the simulated CPU "
                                    f"{'crashed' if state == CPU_CRASHED else 'stopped'} at "
                                    f"t={self.now_us:.0f} µs (pc 0x{self._lib.vboard_pc(self._board):05x})")
        if self._imu_error is not None:
            error, self._imu_error = self._imu_error, None
            raise VirtualBoardError(f"IMU model failed during an I2C read: {error}") from error
        state = self.plant.state
        if any(drive) or state.stopped or float(np.max(np.abs(state.length_rate_mm_s))) > RESTING_RATE_MM_S:
            self.plant.step(dt_us * 1e-6, drive=drive)
        # else the mechanism rests (no drive, motors run down): stepping would change nothing
        # measurable, and skipping it keeps an idle board well ahead of real time
        self._write_pots()

    def _write_pots(self) -> None:
        state = self.plant.state
        if self.keep_truth:
            self.truth.append((self.now_us, state.pose.copy(), state.lengths_mm.copy()))
        if self._pot_level_per_count is not None:
            for k, raw in enumerate(self.pots.read(state.lengths_mm)):
                self._lib.vboard_set_pot_analog(self._board, k, float(raw) * self._pot_level_per_count)
            return
        for k, raw in enumerate(self.pots.read(state.lengths_mm)):
            self._lib.vboard_set_pot_raw(self._board, k, int(raw))

    @staticmethod
    def _oversampled(rig) -> bool:
        return any(a.adc_bits > ADC_BITS for a in rig.actuators)

    def _write_imu(self, imu: int, now_us: float) -> None:
        dt_s = max(0.0, now_us - self._imu_read_us[imu]) * 1e-6
        self._imu_read_us[imu] = now_us
        values = self.imus[imu].read(self.plant.state, dt_s)
        for a in range(6):
            self._imu_buffer[a] = int(values[a])
        self._lib.vboard_set_imu(self._board, imu, self._imu_buffer, TEMPERATURE_25C_RAW)

    def _on_imu_read(self, _context, imu: int) -> None:
        # runs inside vboard_run_cycles; an exception cannot cross the C frames, so keep it
        try:
            self._write_imu(imu, self.now_us)
        except BaseException as exc:  # noqa: BLE001 - re-raised after the slice
            self._imu_error = exc

    def _take_bytes(self) -> bytes:
        chunks = []
        while True:
            n = self._lib.vboard_uart_read(self._board, self._rx_buffer, len(self._rx_buffer))
            if n == 0:
                break
            chunks.append(self._rx_buffer.raw[:n])
        return b"".join(chunks)

    def _take_frames(self) -> list[bytes]:
        raw = self._take_bytes()
        if not raw:
            return []
        data = self._partial + raw
        cut = data.rfind(b"\x00") + 1
        self._partial = data[cut:]
        # one bytes object per frame, so a full link buffer skips whole frames
        frames = [part + b"\x00" for part in data[:cut].split(b"\x00")[:-1]]
        if self.keep_sent:
            self.sent_frames.extend(frames)
        if not self.tx_faults.active:
            return frames
        return [hit for hit in map(self.tx_faults.apply, frames) if hit]

    # --- inspection ------------------------------------------------------------------

    def set_imu_present(self, imu: int, present: bool) -> None:
        """Disconnect (or reconnect) one MPU-9250 from the bus."""
        self._lib.vboard_set_imu_present(self._board, imu, 1 if present else 0)

    def imu_register(self, imu: int, reg: int) -> int:
        return int(self._lib.vboard_imu_register(self._board, imu, reg))

    def read_data(self, address: int) -> int:
        """One byte of the CPU's data space (I/O registers at their data addresses)."""
        return int(self._lib.vboard_read_data(self._board, address))

    def uart_bytes_dropped(self) -> int:
        return int(self._lib.vboard_uart_dropped(self._board))

    def i2c_timing(self) -> I2cTiming:
        s = _I2cStats()
        self._lib.vboard_get_i2c_stats(self._board, ctypes.byref(s))
        n_bytes = s.address_bytes + s.written_bytes + s.read_bytes
        real_bits = I2C_BITS_PER_BYTE * n_bytes + I2C_BITS_PER_CONDITION * (s.starts + s.stops)
        return I2cTiming(
            starts=s.starts, stops=s.stops, bytes=n_bytes, address_nacks=s.address_nacks,
            collisions=s.collisions, imu_reads=tuple(s.imu_reads)[: self.n_imu],
            simulated_wait_us=s.simulated_wait_cycles / CYCLES_PER_US,
            real_bus_us=real_bits * I2C_BIT_US,
        )

    def close(self) -> None:
        if getattr(self, "_board", None) is not None and self._board.value:
            self._lib.vboard_close(self._board)
            self._board = ctypes.c_void_p(None)

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    def __enter__(self) -> VirtualBoard:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()



def virtual_board_factory(firmware: str | Path | None = None, **board_options):
    """A `SessionConfig.device_factory`: builds the virtual board from an `EmulatorConfig`, using
    its seed, joint error, sensor/actuator models and link faults (timing is the firmware's own)."""

    def factory(rig, config) -> VirtualBoard:
        return VirtualBoard(rig, firmware, seed=config.seed, joint_error_mm=config.joint_error_mm,
                            imu_noise=config.imu_noise, pot_noise=config.pot_noise, actuator=config.actuator,
                            faults=config.faults, **board_options)

    return factory

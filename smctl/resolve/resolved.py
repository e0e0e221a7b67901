"""What a resolved spec holds: everything a run needs, computed and checked before anything is written."""

from __future__ import annotations

from dataclasses import dataclass, field

from firmware_model.params import Compiled

from smctl.resolve.robust import RobustRange
from smctl.spec.experiment import Spec


@dataclass(frozen=True)
class SpecWarning:
    """Something a run can do but should be told about (a plant outside the robust range): printed by
    `smctl validate` and `smctl run` on stderr and recorded in the run's metadata; never an error."""

    field: str  # the spec field it is about
    message: str

    def text(self, file=None) -> str:
        return f"warning: {file + ': ' if file else ''}{self.field}: {self.message}"

    def as_dict(self) -> dict:
        return {"field": self.field, "message": self.message}


@dataclass
class AxisResolved:
    index: int
    node_id: int
    law: str
    gain_nominal: float
    pole: float | None  # 1 - T d of the law (eq17/eq42)
    robust_range: tuple[float, float] | None  # stable range of the true/nominal gain ratio r, sigma-only model (18)
    compiled: Compiled
    firmware_law: str  # law the firmware runs ("off" for eq17)
    robust_full: RobustRange | None = None  # the same from the full sampled loop (smctl.resolve.robust); None: sign law
    gain_true: float | None = None  # the plant's G*Bi at t = 0 (an arm: KT_j (M^-1)_jj at the initial pose)

    def as_dict(self) -> dict:
        return {
            "axis": self.index,
            "node_id": self.node_id,
            "law": self.law,
            "nominal_gain": self.gain_nominal,
            "closed_loop_pole": self.pole,
            "robust_gain_ratio_range": list(self.robust_range) if self.robust_range else None,
            "robust_gain_ratio_range_model": "sigma-only recursion (18): 0 < r < 4/(2 + T d)" if self.robust_range else None,
            "robust_gain_ratio_range_full": self.robust_full.as_dict() if self.robust_full else None,
            "plant_gain": self.gain_true,
            "gain_ratio": self.gain_true / self.gain_nominal if self.gain_true and self.gain_nominal else None,
            "firmware_law": self.firmware_law,
            "registers": self.compiled.named(),
            "q_formats": self.compiled.formats,
            "lsb": self.compiled.lsb,
            "accumulator_headroom_bits": self.compiled.headroom_bits,
            "tap_error_bound_lsb": self.compiled.coef_error_lsb,
            "taps": self.compiled.taps_si,
        }


@dataclass
class Resolved:
    spec: Spec
    file: str
    runs_on: str  # "fixed" | "float"
    T_ns: int
    n_ticks: int
    host_ns: int
    bit_ns: int
    hb_ns: int
    axes: list[AxisResolved]
    bus_bits_per_s_worst: float
    bus_load_worst: float  # fraction of the bitrate
    frames_per_s: float
    notes: list[str] = field(default_factory=list)
    warnings: list[SpecWarning] = field(default_factory=list)  # a run may go on; validate and run print them
    robust_workspace: list[RobustRange] = field(default_factory=list)  # work space: per direction and loop

    # axis 0 shortcuts (single-axis code and reports)
    @property
    def compiled(self) -> Compiled:
        return self.axes[0].compiled

    @property
    def pole(self):
        return self.axes[0].pole

    @property
    def robust_range(self):
        return self.axes[0].robust_range

    @property
    def firmware_law(self):
        return self.axes[0].firmware_law

    @property
    def gain_nominal(self):
        return self.axes[0].gain_nominal

    def as_dict(self) -> dict:
        return {
            "runs_on": self.runs_on,
            "T_ns": self.T_ns,
            "n_ticks": self.n_ticks,
            "host_period_ns": self.host_ns,
            "bit_ns": self.bit_ns,
            "heartbeat_ns": self.hb_ns,
            "frames_per_s": self.frames_per_s,
            "bus_load_worst_case": self.bus_load_worst,
            "axes": [a.as_dict() for a in self.axes],
            "warnings": [w.as_dict() for w in self.warnings],
            **({"robust_workspace": [r.as_dict() for r in self.robust_workspace]} if self.robust_workspace else {}),
            # axis 0, flat (single-axis readers)
            **{k: v for k, v in self.axes[0].as_dict().items() if k not in ("axis",)},
        }

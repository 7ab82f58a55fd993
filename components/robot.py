"""Physical parameters of the tri-wheeled robot and the inertias of eq. (31).

Contract
--------
Parameters (Section V of the paper, plus b), SI units:
    a        wheel radius [m]
    rho_r    mass centre C_4 to rear axle Q_r [m]
    rho_f    mass centre C_4 to front wheel C_3 [m]
    l, w     platform length and width [m]
    m_p      platform mass [kg];  m_p_edge  mass of the platform edge m'_p [kg]
    m_w      wheel mass [kg];     m_w_rim   mass of the wheel rim m'_w [kg]
    b        half the rear-axle width [m] (not in the paper: 0.5 m, derived from the
             paper's Theta_true = [eta_a^2 I_1, I_2, I_3, I_m], docs/reconstruction.md)
Derived (eq. 31): rho, eta_a = a/rho, eta_b = b/rho, I_m, I_p, I_1, I_2, I_3,
and Theta = [eta_a^2 I_1, I_2, I_3, I_m] (Sec. IV-C).
"""

from dataclasses import dataclass, fields

from .errors import require_positive
from .parameters import parameter


@dataclass(frozen=True)
class RobotParameters:
    """Geometry and masses of the robot; every field must be finite and > 0."""

    a: float = parameter(0.3, "m", "wheel radius")
    rho_r: float = parameter(0.5, "m", "mass centre to rear axle")
    rho_f: float = parameter(0.75, "m", "mass centre to front wheel")
    l: float = parameter(1.75, "m", "platform length")  # noqa: E741 - the paper's l
    w: float = parameter(1.5, "m", "platform width")
    m_p: float = parameter(20.0, "kg", "platform mass")
    m_p_edge: float = parameter(6.0, "kg", "mass of the platform edge m'_p")
    m_w: float = parameter(1.0, "kg", "wheel mass")
    m_w_rim: float = parameter(2.0, "kg", "mass of the wheel rim m'_w")
    b: float = parameter(0.5, "m", "half the rear-axle width")

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, require_positive("robot", f.name, getattr(self, f.name)))

    @property
    def rho(self) -> float:
        """Wheel base rho = rho_r + rho_f [m]."""
        return self.rho_r + self.rho_f

    @property
    def eta_a(self) -> float:
        """eta_a = a / rho (Sec. III-C)."""
        return self.a / self.rho

    @property
    def eta_b(self) -> float:
        """eta_b = b / rho (Sec. III-C)."""
        return self.b / self.rho

    @property
    def I_m(self) -> float:
        """I_m = m'_w a^2 / 2 (eq. 31) [kg m^2]."""
        return self.m_w_rim * self.a ** 2 / 2.0

    @property
    def I_p(self) -> float:
        """I_p = m'_p (w^2 + l^2) / 3 (eq. 31) [kg m^2]."""
        return self.m_p_edge * (self.w ** 2 + self.l ** 2) / 3.0

    @property
    def I_1(self) -> float:
        """I_1 = 3 I_m + I_p + 4 (b/a)^2 I_m + 2 m_w b^2 + m_p rho_r^2 (eq. 31) [kg m^2]."""
        return (3.0 * self.I_m + self.I_p + 4.0 * (self.b / self.a) ** 2 * self.I_m
                + 2.0 * self.m_w * self.b ** 2 + self.m_p * self.rho_r ** 2)

    @property
    def I_2(self) -> float:
        """I_2 = 4 I_m + 2 m_w a^2 + m_p a^2 (eq. 31) [kg m^2]."""
        return 4.0 * self.I_m + 2.0 * self.m_w * self.a ** 2 + self.m_p * self.a ** 2

    @property
    def I_3(self) -> float:
        """I_3 = m_w a^2 + 2 I_m (eq. 31) [kg m^2]."""
        return self.m_w * self.a ** 2 + 2.0 * self.I_m

    @property
    def Theta(self) -> tuple[float, float, float, float]:
        """Parameter vector Theta = [eta_a^2 I_1, I_2, I_3, I_m] of eq. (38)."""
        return (self.eta_a ** 2 * self.I_1, self.I_2, self.I_3, self.I_m)

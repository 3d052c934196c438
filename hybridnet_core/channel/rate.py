"""Link rates: SINR, Shannon capacity R of (7), and the LoRa bit rate of Sec. II.A."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def sinr(received_w: ArrayLike, interference_w: ArrayLike, noise_w: float) -> np.ndarray:
    """Signal-to-interference-plus-noise ratio P g / (N_0 + I), as in (25)."""
    return np.asarray(received_w, dtype=float) / (noise_w + np.asarray(interference_w, dtype=float))


def shannon_capacity_bps(bandwidth_hz: float, sinr_linear: ArrayLike) -> np.ndarray:
    """Channel capacity R = B log2(1 + SINR) of (7)."""
    return bandwidth_hz * np.log2(1.0 + np.asarray(sinr_linear, dtype=float))


def lora_bit_rate_bps(spreading_factor: int, bandwidth_hz: float, coding_rate: float) -> float:
    """LoRa bit rate R_b = SF (BW / 2^SF) CR (Semtech AN1200.22), Sec. II.A's settings."""
    return spreading_factor * bandwidth_hz / 2.0**spreading_factor * coding_rate


def transmission_time_s(packet_bytes: float, rate_bps: ArrayLike) -> np.ndarray:
    """Time to send one packet of ``packet_bytes`` at ``rate_bps``: 8 mu / R."""
    return 8.0 * packet_bytes / np.asarray(rate_bps, dtype=float)


def data_rate_bps(capacity_bps: ArrayLike, model: str, lora_bps: float) -> np.ndarray:
    """Bit rate of a data transmission over a link of Shannon capacity ``capacity_bps``.

    ``model`` "lora": the LoRa PHY rate ``lora_bps`` of Sec. II.A, which no link carries
    above its capacity (min of the two); "shannon": the capacity itself.
    """
    cap = np.asarray(capacity_bps, dtype=float)
    if model == "lora":
        return np.minimum(cap, lora_bps)
    if model == "shannon":
        return cap
    raise ValueError(f"data_rate must be 'lora' or 'shannon' (got {model!r})")

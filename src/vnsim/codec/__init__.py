"""Encoder/decoder: the dynamic box quantizer (docs/semantics.md#quantizer)."""

from vnsim.codec.quantizer import BoxQuantizer, Update, cell_index, decode_bits, grow, packet_bits, refine

__all__ = ["BoxQuantizer", "Update", "cell_index", "decode_bits", "grow", "packet_bits", "refine"]

"""Amaranth EHW generator: FAB, layer, core, CBS registers, bus adapters, emitters.

Planned in the issue "Amaranth EHW generator, bus interfaces and a
bitstream-ready DE10-Nano project"; it reads the same Architecture and FE
tables as vpld_hw.soft.
"""

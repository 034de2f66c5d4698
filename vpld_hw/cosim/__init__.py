"""cocotb + Verilator co-simulation of the generated EHW.

* :mod:`~vpld_hw.cosim.runner` -- cached Verilator builds per architecture,
  bus and generator; bus-operation scripts (:mod:`~vpld_hw.cosim.tb_script`);
* :mod:`~vpld_hw.cosim.drivers` -- cocotb bus masters (our AXI3, cocotbext-axi's
  AXI-Lite, Avalon-MM, PIO) behind the board driver's AsyncBus interface;
* :mod:`~vpld_hw.cosim.ehw` -- the ``ehw-sim`` Evaluator: the simulator as a
  loopback server (:mod:`~vpld_hw.cosim.tb_server`) the GA talks to;
* :mod:`~vpld_hw.cosim.check` -- the equivalence checker (``vpld-hw cosim check``);
* :mod:`~vpld_hw.cosim.bulk` -- bulk mode: the bare core in a C++ harness,
  and the trace that names where hardware and software first differ;
* :mod:`~vpld_hw.cosim.bench` -- throughput per bus and in bulk mode.

See docs/cosim.md.
"""

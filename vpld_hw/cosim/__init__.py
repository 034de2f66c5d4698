"""cocotb + Verilator co-simulation of the generated EHW.

* :mod:`~vpld_hw.cosim.runner` -- cached Verilator builds per architecture,
  bus and generator; bus-operation scripts (:mod:`~vpld_hw.cosim.tb_script`);
* :mod:`~vpld_hw.cosim.drivers` -- cocotb bus masters (our AXI3, cocotbext-axi's
  AXI-Lite, Avalon-MM, PIO) behind the board driver's AsyncBus interface;
* :mod:`~vpld_hw.cosim.bfm` -- the fast path: a C++ bus master compiled into the
  Verilator model (``bfm.cpp``) runs whole batches of the driver's bus operations
  with the cocotb masters' handshakes and clock counts, behind the driver's Bus;
* :mod:`~vpld_hw.cosim.ehw` -- the ``ehw-sim`` Evaluator on either master (fast,
  or the cocotb simulator as a loopback server, :mod:`~vpld_hw.cosim.tb_server`);
* :mod:`~vpld_hw.cosim.check` -- the equivalence checker (``vpld-hw cosim check``);
* :mod:`~vpld_hw.cosim.bulk` -- bulk mode: the bare core in a C++ harness,
  and the trace that names where hardware and software first differ;
* :mod:`~vpld_hw.cosim.bench` -- throughput per bus on both masters and in bulk mode;
* :mod:`~vpld_hw.cosim.verilator` -- the tool chain both paths share (versions, compilers,
  FST support, the shared Verilator run-time library).

See docs/cosim.md.
"""

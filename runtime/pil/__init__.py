"""``ftsmc pil``: the exported firmware bundle in the loop (SPEC §13).

The bundle runs unchanged in ``qemu-system-arm`` (mps2-an386 Cortex-M4F, mps2-an500 Cortex-M7)
and, for reference, as a host build of the same sources; the host steps the plant one control
period per exchange. Modules: :mod:`.transport` (frames over two FIFOs, timeouts),
:mod:`.firmware` (bundle, PIL board, builds, the instruction-counting plugin), :mod:`.world`
(plant and the sensing seam), :mod:`.loop` (the lockstep loop), :mod:`.report` (pil.json,
equivalence), :mod:`.cli` (the command).
"""

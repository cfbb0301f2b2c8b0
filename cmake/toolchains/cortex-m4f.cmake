# Cortex-M4F (single-precision FPv4-SP-D16), hard-float ABI. The core computes in
# double, which this FPU does not have: every double operation is a call into
# libgcc's software floating point (IEEE-754 correctly rounded, so the trace
# still equals the host's bit for bit; many times the instructions per tick).
# The test board: qemu's mps2-an386 (MPS2 with the AN386 Cortex-M4 image).
set(FEEDRIG_TARGET_CPU_FLAGS "-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -mthumb")
include(${CMAKE_CURRENT_LIST_DIR}/arm-none-eabi.cmake)

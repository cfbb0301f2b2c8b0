# Cortex-M7 with the double-precision FPU (FPv5-D16), hard-float ABI: every
# double operation of the firmware core is one FPU instruction.
# The test board: qemu's mps2-an500 (an MPS2 with the AN500 Cortex-M7 image).
set(FEEDRIG_TARGET_CPU_FLAGS "-mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard -mthumb")
include(${CMAKE_CURRENT_LIST_DIR}/arm-none-eabi.cmake)

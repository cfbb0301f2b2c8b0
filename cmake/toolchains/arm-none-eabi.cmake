# Shared part of the Cortex-M toolchain files: Debian's gcc-arm-none-eabi with
# newlib (libnewlib-arm-none-eabi), bare metal. A toolchain file per core sets
# FEEDRIG_TARGET_CPU_FLAGS and includes this one.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_ASM_COMPILER arm-none-eabi-gcc)
set(CMAKE_AR arm-none-eabi-ar)
set(CMAKE_RANLIB arm-none-eabi-ranlib)
set(CMAKE_SIZE arm-none-eabi-size)
set(CMAKE_NM arm-none-eabi-nm)
set(CMAKE_OBJDUMP arm-none-eabi-objdump)
# no operating system to link a test program for: try-compiles build a library
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

# -ffp-contract=off, as on the host: the Cortex-M7's FPv5 has fused multiply-add
# (VFMA.F64) and GCC fuses a * b + c into it by default in GNU mode (and in any
# C++ mode), which rounds once instead of twice and changes the trace against
# the host. (-std=c11 already implies it for C; stated here so that no mode
# or language reached from this build can turn it back on.)
# -ffunction-sections/-fdata-sections: the linker drops what a program does not use.
set(CMAKE_C_FLAGS_INIT "${FEEDRIG_TARGET_CPU_FLAGS} -ffp-contract=off -ffunction-sections -fdata-sections")
set(CMAKE_ASM_FLAGS_INIT "${FEEDRIG_TARGET_CPU_FLAGS}")
set(CMAKE_EXE_LINKER_FLAGS_INIT "${FEEDRIG_TARGET_CPU_FLAGS} -Wl,--gc-sections")

set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)

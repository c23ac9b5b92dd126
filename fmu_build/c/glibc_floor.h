/* glibc_floor.h -- bind the libm functions whose default symbol version is newer than GLIBC_2.17
   (manylinux2014's floor) to their oldest version, so that a native FMU's linux64 binary loads on
   any glibc >= 2.17 (issue 18 sec. 8).  Forced into every translation unit of the linux64 build
   (gcc -include glibc_floor.h, fmu_build/native_build.py), also the CasADi-generated ones.

   exp, log, pow (GLIBC_2.29) and hypot (GLIBC_2.35) got new symbol versions when glibc dropped
   their SVID error-handling wrappers; the computation behind both versions is the same code of the
   glibc the binary runs on (the old version adds only the errno/matherr compatibility), so results
   are unchanged on the build machine (tests/test_fmu_standard.py compares both runtimes bit for bit).
   Only x86_64 glibc: its base version is GLIBC_2.2.5 (aarch64 starts at 2.17; MinGW, musl: nothing). */
#ifndef SHIMMY_GLIBC_FLOOR_H
#define SHIMMY_GLIBC_FLOOR_H
#if defined(__linux__) && defined(__x86_64__)
#include <features.h>
#if defined(__GLIBC__)
__asm__(".symver exp,exp@GLIBC_2.2.5");
__asm__(".symver log,log@GLIBC_2.2.5");
__asm__(".symver pow,pow@GLIBC_2.2.5");
__asm__(".symver exp2,exp2@GLIBC_2.2.5");
__asm__(".symver log2,log2@GLIBC_2.2.5");
__asm__(".symver hypot,hypot@GLIBC_2.2.5");
__asm__(".symver expf,expf@GLIBC_2.2.5");
__asm__(".symver logf,logf@GLIBC_2.2.5");
__asm__(".symver powf,powf@GLIBC_2.2.5");
__asm__(".symver exp2f,exp2f@GLIBC_2.2.5");
__asm__(".symver log2f,log2f@GLIBC_2.2.5");
#endif
#endif
#endif /* SHIMMY_GLIBC_FLOOR_H */

/*
 * fx_signals.h - THE table of signal formats of the flexarm firmware.
 *
 * Every physical quantity inside firmware/core and firmware/app is an int32 in
 * the Q format listed here (or the integer type stated). Control laws never see
 * device units: the app converts raw device values to these formats once, at the
 * edge. Modules that add a signal append a row (a FXS_<NAME>_Q macro plus the
 * comment line with unit, range and LSB) instead of inventing a local format.
 *
 * Notation: "Qn" = int32 with n fractional bits, value = raw / 2^n.
 *
 * | quantity                          | unit     | format        | range          | LSB       |
 * |-----------------------------------|----------|---------------|----------------|-----------|
 * | angle (joint, link point, y)      | rad      | Q27           | +-16 rad       | 7.5e-9    |
 * | angular velocity                  | rad/s    | Q24           | +-128 rad/s    | 6.0e-8    |
 * | angular acceleration              | rad/s^2  | Q20           | +-2048         | 9.5e-7    |
 * | linear (tip) acceleration         | m/s^2    | Q24           | +-128 m/s^2    | 6.0e-8    |
 * | torque                            | N m      | Q20           | +-2048 N m     | 9.5e-7    |
 * | generic gain                      | per gain | Q16           | +-32768        | 1.5e-5    |
 * | shaper impulse amplitude          | 1        | Q30, sum 2^30 | [0, 1]         | 9.3e-10   |
 * | shaper design frequency           | Hz       | Q16 (uint32)  | (0, fs/4]      | 1.5e-5 Hz |
 * | shaper design damping ratio       | 1        | Q30           | [0, 0.99)      | 9.3e-10   |
 * | filter SOS coefficients b, a      | 1        | Q30 (|a1| < 2) | see butter.h  | 9.3e-10   |
 * | filter cutoff frequency           | Hz       | Q16 (uint32)  | [fs/1000, fs/4]| 1.5e-5 Hz |
 * | sample rate                       | Hz       | uint32        | [1, 100000]    | 1 Hz      |
 * | shaper centroid lag               | ticks    | Q16 (uint32)  | [0, 4095]      | 1.5e-5    |
 * | trajectory pos / vel / acc        | rad, rad/s, rad/s^2 | Q27 / Q24 / Q20 | as above | as above |
 * | time                              | ticks    | uint32 index  | 1/FXS_TICK_HZ  | 1 tick    |
 * | trajectory duration               | ticks    | uint32        | [1, 2^31)      | 1 tick    |
 * | design-time wide intermediate     | 1        | W56 (int64)   | +-128          | 1.4e-17   |
 *
 * Device units exist only in firmware/app: encoder counts (int32, wrapping like
 * the hardware counter), accelerometer ADC counts (int16, +-5 g = +-5 V at 1 V/g),
 * amplifier commands as DAC codes (int16, +-32767 = +-10 V).
 */
#ifndef FLEXARM_FX_SIGNALS_H
#define FLEXARM_FX_SIGNALS_H

#include "fx.h"

#define FXS_ANGLE_Q 27        /* rad,      +-16,     LSB 7.5e-9  */
#define FXS_ANG_VEL_Q 24      /* rad/s,    +-128,    LSB 6.0e-8  */
#define FXS_ANG_ACC_Q 20      /* rad/s^2,  +-2048,   LSB 9.5e-7  */
#define FXS_LIN_ACC_Q 24      /* m/s^2,    +-128,    LSB 6.0e-8  */
#define FXS_TORQUE_Q 20       /* N m,      +-2048,   LSB 9.5e-7  */
#define FXS_GAIN_Q 16         /* per gain, +-32768,  LSB 1.5e-5  */
#define FXS_SHAPER_AMP_Q 30   /* 1, [0, 1], amplitudes of one shaper sum to 2^30 */
#define FXS_SHAPER_FREQ_Q 16  /* Hz, uint32, (0, fs/4] */
#define FXS_SHAPER_ZETA_Q 30  /* 1, [0, 0.99) */
#define FXS_FILTER_COEF_Q 30  /* 1, SOS b and a coefficients (butter.h) */
#define FXS_FILTER_FREQ_Q 16  /* Hz, uint32 */

/* Conversion factors between formats of the table (shift counts). */
#define FXS_ANGLE_TO_ANG_VEL_SHIFT (FXS_ANGLE_Q - FXS_ANG_VEL_Q) /* 3 */

/* The tick rate of the control loop, Hz: the one constant every tick-rate dependence of
 * the core derives from (the rate-estimate and shaped-velocity factors below, the Nyquist
 * bound of the rate filter, the sample rate the shapers, the Butterworth and the moves are
 * designed at, the inversion's integration step). The core's step functions take time as a
 * tick index only; a study at another rate changes this value (the checks below say where
 * a factor is exact only for some rates). */
#define FXS_TICK_HZ 1000u
/* One tick in microseconds. */
#define FXS_TICK_US (1000000u / FXS_TICK_HZ)
#if FXS_TICK_HZ == 0 || 1000000u % FXS_TICK_HZ != 0
#error "FXS_TICK_HZ: a tick must be a whole number of microseconds"
#endif

/* A difference of two angles one tick apart (rad Q27 per tick) as a rate (rad/s Q24):
 * times FXS_TICK_HZ and FXS_ANGLE_TO_ANG_VEL_SHIFT bits down, one whole factor
 * (125 at 1 kHz), so the conversion is exact, without rounding. */
#define FXS_ANGLE_DIFF_TO_ANG_VEL (FXS_TICK_HZ >> FXS_ANGLE_TO_ANG_VEL_SHIFT)
#if FXS_TICK_HZ % (1u << FXS_ANGLE_TO_ANG_VEL_SHIFT) != 0
#error "FXS_ANGLE_DIFF_TO_ANG_VEL is exact only for a tick rate that is a multiple of 8 Hz"
#endif

#endif /* FLEXARM_FX_SIGNALS_H */

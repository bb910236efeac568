/*
 * ctl_status.h - status codes shared by the controller modules (ctl, pd,
 * accfb, slew, inversion, observer). 0 is success, errors are negative.
 */
#ifndef FLEXARM_CTL_STATUS_H
#define FLEXARM_CTL_STATUS_H

#define CTL_OK 0
#define CTL_ERR_ARG (-1)        /* NULL pointer, joint index or enum out of range */
#define CTL_ERR_PARAM (-2)      /* a parameter outside its documented range */
#define CTL_ERR_GAMMA (-3)      /* inversion: Gamma(eta) <= the safety margin (unstable sink) */
#define CTL_ERR_MODE (-4)       /* mode not available for this joint / amplifier / configuration */
#define CTL_ERR_STATE (-5)      /* not configured yet */
#define CTL_ERR_MOVE (-6)       /* move target or duration out of range */
#define CTL_ERR_SINGULAR (-7)   /* model matrix not positive definite / not invertible */
#define CTL_ERR_DEPENDENCY (-8) /* a signal-core module (butter, shaper, traj) refused its part */
#define CTL_ERR_UNSTABLE (-9)   /* observer: the estimation error does not decay (checked at configure) */

#endif /* FLEXARM_CTL_STATUS_H */

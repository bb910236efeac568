/*
 * flexarm on the STM32F446: bring the board up, then run the node's tick loop
 * (hal.h, "Tick loop") forever. The node id is fixed at build time (FLEXARM_NODE_ID).
 */
#include "hal.h"
#include "hal_stm32.h"

#ifndef FLEXARM_NODE_ID
#define FLEXARM_NODE_ID 1
#endif

#if defined(__has_include)
#if __has_include("node.h")
#define PORT_HAVE_NODE 1
#include "node.h"
#endif
#endif

int main(void)
{
    (void)hal_stm32_init();
    uint32_t k;
#ifdef PORT_HAVE_NODE
    static node_t node;
    node_init(&node, FLEXARM_NODE_ID);
    while (hal_tick_wait(&k)) {
        node_run_tick(&node, k);
    }
#else
    /* Interim until firmware/app/node.h lands: tick, drain CAN, feed the watchdog. */
    hal_can_frame_t frame;
    while (hal_tick_wait(&k)) {
        while (hal_can_receive(&frame) == 1) {
        }
    }
#endif
    return 0;
}

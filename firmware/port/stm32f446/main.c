/*
 * flexarm on the STM32F446: bring the board up, then run the node's tick loop
 * (hal.h, "Tick loop") forever. The node id is fixed at build time (FLEXARM_NODE_ID).
 */
#include "hal.h"
#include "hal_stm32.h"

#ifndef FLEXARM_NODE_ID
#define FLEXARM_NODE_ID 1
#endif

#include "node.h"

int main(void)
{
    static node_t node;
    (void)hal_stm32_init();
    node_init(&node, FLEXARM_NODE_ID);
    while (node_run_tick(&node)) {
    }
    return 0;
}

/*
 * Scenarios 5 and 6, "two_link_node" and "one_link_node": the whole firmware node
 * (firmware/app/node.h, node_step: supervisor, raw -> SI at the edge, the controller,
 * SI -> DAC codes, trace) on raw sensor values recorded from a closed-loop run of the
 * plant with the host build of the same node (flexarm.binding.node).
 * Config: node id, request count R, then R requests of 5 words (tick, kind, a, b, c),
 *   applied in order before node_step of their tick: kind 1 parameter SET (a = id,
 *   b = raw value), 2 move (a = joint, b = target rad Q27, c = duration ms | profile << 16,
 *   profile as node_move),
 *   3 mode (a = joint, b = mode).
 * Inputs per tick (13): encoder[3] counts, accel[3], tach[3], strain[3] ADC counts, valid.
 * Outputs per tick (15): dac[3], command flags, faults, state, moving, then for joints
 *   0 and 1: angle Q27, tip acceleration Q24, command, reference Q27 (trace signals).
 */
#ifndef FLEXARM_SCEN_NODE_H
#define FLEXARM_SCEN_NODE_H

#include "replay.h"

extern const replay_scenario_t scen_node_two_link;
extern const replay_scenario_t scen_node_one_link;

#endif

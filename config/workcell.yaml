# Workcell of the fetch planner: a Kinova Gen2 arm (JACO2 6-DOF, j2n6s300) on the assembly table.
# Frame: j2n6s300_link_base (robot mounting point on the table top, z up, x towards the person).
# Lengths in metres, angles in radians unless the key ends in _deg. Read by assembly_assist.planner.workcell.
#
# Storage is on the robot's right (-y), the staging tray on its left (+y), the person beyond the
# table edge (+x). Every part is grasped top-down (tool z axis pointing down):
# the grasp point is the slot position raised by grasp_height, the tool x axis at the slot's yaw,
# optionally turned about the tool axis by any of tool_rotations_deg (the planner picks the
# rotation and IK branch giving the shortest fetch from where the arm is). Pre-grasp:
# approach_distance above the grasp; lift: lift_height above it. Slots of a type are taken in
# turn; after the last one the first again (storage refilled). The parts in storage are
# obstacles (all but the one taken and those of its type taken before it), so the layout leaves
# the open fingers room: they reach 0.11 m from the tool axis along the tool's x axis (35 mm past
# a 0.15 m board's edges) and 0.05 m across it, from 14 mm below the tool.
# A part's size is its bounding box as it stands in a slot (x along the slot's yaw, y across, z up
# from the slot position), for the collision checks and the tilt and speed limits of the part.

# Where the arm waits (and returns after the node's home_after): a standby pose above the storage,
# tool pointing down at (0.20, -0.40, 0.30), so a fetch from it starts with the hand already turned
# for a top-down grasp. From Kinova's own home ([4.8047, 2.9248, 1.0020, 4.2032, 1.4458, 1.3233],
# tool horizontal) the move to the first pre-grasp took about 2 s longer (joint 4 turns 1.9 rad).
# Joint 6 sets the hand's yaw: 0.5810 is 60 degrees short of the previous 1.6282, near the grasp
# yaw of the boards and shelves (two grasp rotations each, against twelve or four for the
# columns and connectors); it brought their first move from 2.2-2.6 s down to 1.3-1.7 s.
home: [4.1174, 3.6072, 1.6410, 5.8883, 1.3895, 0.5810]

limits:
  # Per joint, derived from the Gen2 hardware (../shared/KINOVA_GEN2.md): velocity 0.9 of the
  # hardware maximum (0.628 rad/s joints 1-3, 0.838 rad/s joints 4-6), leaving 10 % for the
  # driver, which replays the points' velocities open loop and must be able to catch up;
  # acceleration and jerk at the top of the ranges suggested there (no official figures exist:
  # 0.5-1.0 rad/s^2 and 2-5 rad/s^3 for joints 1-3, about 1.5x for joints 4-6), since the
  # planner keeps every sample within them and the carried parts weigh little.
  velocity: [0.565, 0.565, 0.565, 0.754, 0.754, 0.754]    # rad/s
  acceleration: [1.0, 1.0, 1.0, 1.5, 1.5, 1.5]            # rad/s^2
  jerk: [5.0, 5.0, 5.0, 7.5, 7.5, 7.5]                    # rad/s^3

sample_period: 0.01           # s: trajectories are sampled at 100 Hz

gripper:                      # j2n6s300_joint_finger_1..3, rad (kinova-ros xacro: 0 .. 1.51)
  open: 0.0
  closed: 1.2                 # commanded closed angle; the fingers stop on the part before it
  closing_time: 1.0           # s to close (and to open): about a second (KINOVA_GEN2.md); the
                              # arm rests at the grasp this long, and at a tray slot's release
  withdraw: 0.025             # m: after a release the hand first rises straight up along the part
                              # (the withdraw) until the tool is this far above the part's top, so
                              # the open fingers slide off it and never drag it; from there the
                              # part is an obstacle like any other. The open fingers of the
                              # collision model reach 13.8 mm below the tool, so at least that
                              # plus safety.clearance: 23.8 mm (the collision checker refuses a
                              # workcell with less); each mm more lengthens every fetch

ik:
  position_tolerance: 1.0e-4  # m
  rotation_tolerance_deg: 0.05
  iterations: 40              # damped least-squares iterations per solve
  restarts: 8                 # random seeds solved together with the previous waypoint's solution
  random_seed: 0              # the restarts are drawn once, from this seed
  singularity_margin_deg: 10.0   # keep joint 3 this far from 180 deg, joint 5 from 180/360 deg

handover:                     # tool pose where the person takes the part
  # Top-down, like every grasp, so the part hangs upright under the hand from the grasp to the
  # release (within safety.max_tilt_deg) and the person takes it from the side or below; a
  # column's lower end hangs grasp_height below the tool (0.10 m above the table here); a
  # board or shelf is presented flat and end-on, its near end towards the person, who takes it
  # by that end (the long board's end 0.30 m from the hand, still above the table).
  position: [0.50, -0.15, 0.35]
  rpy_deg: [180.0, 0.0, 90.0]   # tool z axis straight down, tool x along +y, as at the boards'
                                # grasps. With tool x along +x (boards along the table edge) every
                                # carry turned a board a quarter turn (joint 6 1.6 rad: the shelf's
                                # carry 2.7 s, now 2.0 s), and the long board's end came within the
                                # clearance of the upper arm, so it was carried around (6.4 s)
  approach: [-0.10, -0.14, -0.10]  # carry waypoint = handover + approach (base frame): the planner
                                # lengthens it (or turns it, see fetch_planner) to the nearest
                                # point where the part is outside every person zone. From below
                                # and the storage's side, so the carry waypoint lies near the
                                # lifted parts and the place line runs from there to the handover:
                                # from home every slot's release 8.2-8.9 s, 9.08 s median before
                                # (measured when chosen, before the storage obstacles)
                                # (from behind, [-0.20, -0.10, 0.05]: 8.2-10.3 s, the bookcase
                                # shelves over 10 s). Within 0.02 m of it in x and y and 0.01 m
                                # in z the same; at z -0.08 or -0.12 some parts' nearest carry
                                # waypoints fail and they are carried around (up to 13 s)
  retreat: [-0.12, -0.12, 0.10]  # after the withdraw (gripper.withdraw) the hand heads this way:
                                # back, up and towards the storage (straight back made chained
                                # fetches ~1 s slower), and stops where the tool is just out of the
                                # person zones (the retreat waypoint, where the next fetch or the
                                # way home starts); the configured point itself, 0.20 m from the
                                # release, lies inside the handover's zone
  dwell: 1.0                    # s at rest at the handover (the fingers open meanwhile)

tray:                         # staging tray: parts placed ahead of need, within the person's reach
  # and the arm's, as in a kitting cell. A part is put down as it is picked (top-down, its base at
  # the slot position, the slot's yaw); requested fetches still go to the handover.
  approach: [-0.15, 0.0, 0.15]  # carry waypoint = release + approach: put down from above and
                                # behind, lengthened until the part is outside the person's zone
  retreat: [-0.12, -0.12, 0.10]  # as at the handover. Ending just out of the zones, rather than at
                                # release + retreat after the withdraw, the shelf game's simulated
                                # saving went from 0.6 % to 2.2 %, the bookcase's from 2.7 % to
                                # 3.0 %. (Towards release + retreat, a line from the withdraw
                                # above a long column on tray_1 folded the wrist.)
  # The parts on the tray are obstacles to every fetch. The slots are 0.20 m apart so that a
  # board put down between two others keeps the clearance with its open fingertips (21 mm past
  # the board's edge): with every other slot holding one part type, 9 of 150 fetches were
  # refused (12 since the withdraw: all of the shelf game, a column on tray_3), against 36 at
  # 0.16 m and 37 at 0.18 m (with the nearest slot at y = 0.00, a long
  # board's fetch to it after the handover is refused too). The scheduler fills the slots in
  # this order, so the farthest from the storage comes first: a carry to a farther slot passes
  # over the nearer ones, and a 0.30 m column standing on the nearest refused the fetches to
  # the others (when this was chosen, near first, two-stage saved 0.3 % on the shelf game in
  # the simulation, and 2.2 % far first; the bookcase 3.1 % and 2.4 %).
  slots:
    - {name: tray_1, position: [0.47, 0.42, 0.02], yaw_deg: 90}
    - {name: tray_2, position: [0.47, 0.22, 0.02], yaw_deg: 90}
    - {name: tray_3, position: [0.47, 0.02, 0.02], yaw_deg: 90}

safety:
  person_zone:                # inside this radius of the handover or a tray slot the tool and the
    radius: 0.20              # carried part's far end move no faster than max_speed (m, m/s), in the
    max_speed: 0.25           # spirit of ISO/TS 15066 speed and separation monitoring. The radius is
                              # a hand's length (95th-percentile adult hand about 0.20 m) around where
                              # the person takes the part; at 0.30 m the lines into and out of the zones
                              # made fetches about 2 s slower (the zones of the handover and the tray
                              # merge, so the part had to be carried far around them)
  max_tilt_deg: 20            # the carried part stays within this of upright
  clearance: 0.01             # m kept between the arm (or the carried part) and every obstacle
  via_raise: 0.05             # m: when a check refuses a fetch's candidates, those of the next
                              # carry waypoint are tried, and those with the whole carry (lift
                              # and carry waypoints) this much higher: first when the carried
                              # part came too near a part in storage or on the tray, which it
                              # may pass over. Raised, a long column's lower end passes over the
                              # short columns and the shelf stack: released at 9.24 s from home,
                              # not 10.21 s (the next waypoint's); with the lift alone raised
                              # (before), the carry still dipped into short_column_1
  obstacles:                  # boxes: centre and size (m), axis-aligned in the base frame; tasks:
                              # only in the cell of these tasks (the column rack of the shelf game)
    - {name: table, centre: [0.30, -0.10, -0.02], size: [1.10, 1.30, 0.04]}
    - {name: storage_rack, centre: [0.08, -0.56, 0.03], size: [0.44, 0.22, 0.06], tasks: [shelf_game]}
    - {name: tray, centre: [0.47, 0.22, 0.01], size: [0.30, 0.56, 0.02]}
    - {name: person, centre: [1.05, 0.00, 0.30], size: [0.40, 1.00, 1.60]}

default_task: shelf_game

tasks:
  shelf_game:
    long_column:              # 0.30 m columns standing in a rack: any rotation about the tool axis.
                              # The rack's layout keeps the carried column (hanging 0.25 m under the
                              # hand, low over the storage on its way to the handover) and the open
                              # fingers clear of the others: with the second long column beside
                              # the first (x 0.05, y -0.50), the short ones next (x 0.15 and
                              # 0.25, y -0.50) and the shelf stack at (0.32, -0.32), 10 of the 72
                              # fetches of this task were refused, all of long columns. The shelf
                              # stack at (0.45, -0.40) cost the shelves 2.7 s from home (a finger
                              # near short_column_2 refused the quicker grasp rotation).
                              # long_column_2 at (0.03, -0.56), nearer the base than at (0.05,
                              # -0.60): released at the handover from home at 9.96 s, not 11.8
                              # (near full reach the lift is slow; both with the columns'
                              # approach_distance below); at (0.05, -0.56) sooner, but then 9 of
                              # 30 fetches of short_column_1 from random starts were refused (a
                              # finger or link 4 at long_column_2; measured with the approach
                              # from 0.10 m); at (0.02, -0.56) long_column_1's were refused
      grasp_height: 0.25
      size: [0.04, 0.04, 0.30]
      approach_distance: 0.08   # the open fingertips (13.8 mm under the tool) 16 mm over its top at
                                # the pre-grasp; at 0.10 its fetches took 0.1-0.3 s longer to the
                                # handover (1.2 s to tray_2), at 0.07 long_column_1's were refused
      lift_height: 0.10
      tool_rotations_deg: [0, 30, 60, 90, 120, 150, 180, 210, 240, 270, 300, 330]
      slots:
        - {name: long_column_1, position: [-0.05, -0.50, 0.0], yaw_deg: 0}
        - {name: long_column_2, position: [0.03, -0.56, 0.0], yaw_deg: 0}
    short_column:             # 0.15 m columns standing in the same rack
      grasp_height: 0.12
      size: [0.04, 0.04, 0.15]
      approach_distance: 0.06   # as the long column's: 16 mm over its top (at 0.10: 0.4 s longer)
      lift_height: 0.10
      tool_rotations_deg: [0, 30, 60, 90, 120, 150, 180, 210, 240, 270, 300, 330]
      slots:
        - {name: short_column_1, position: [0.15, -0.53, 0.0], yaw_deg: 0}
        - {name: short_column_2, position: [0.25, -0.56, 0.0], yaw_deg: 0}
    shelf:                    # a stack of five 18 mm boards, taken from the top
      grasp_height: 0.018     # the top face: the open fingertips, 13.8 mm below the tool, clear the table
      size: [0.15, 0.30, 0.018]
      approach_distance: 0.06   # the open fingertips 46 mm over the top face at the pre-grasp; with
                                # the boards, shelves and connectors at 0.10 and 0.08 (before) the
                                # releases at the handover from home came 0.03-0.37 s later (of
                                # both cells' 126 fetches, 1.3 % later in sum; 11 chained ones
                                # sooner, one by 1.17 s)
      lift_height: 0.08
      tool_rotations_deg: [0, 180]
      slots:
        - {name: shelf_1, position: [0.45, -0.38, 0.072], yaw_deg: 90}
        - {name: shelf_2, position: [0.45, -0.38, 0.054], yaw_deg: 90}
        - {name: shelf_3, position: [0.45, -0.38, 0.036], yaw_deg: 90}
        - {name: shelf_4, position: [0.45, -0.38, 0.018], yaw_deg: 90}
        - {name: shelf_5, position: [0.45, -0.38, 0.0], yaw_deg: 90}

  bookcase:                   # stacks side by side, none in another's space (the planner checks),
                              # 0.20 m apart across the boards (0.05 m between them) for the open
                              # fingers, which reach 35 mm past a board's edges. Touching, as they
                              # stood before (long boards y -0.57, shelves -0.25), all 88 fetches
                              # were refused (a finger in the next stack or on a connector)
    long_board:               # a stack of two side boards, behind the short boards
      grasp_height: 0.018     # the top face: the open fingertips, 13.8 mm below the tool, clear the table
      size: [0.15, 0.60, 0.018]
      approach_distance: 0.06   # as the shelf game's shelf
      lift_height: 0.08
      tool_rotations_deg: [0, 180]
      slots:
        - {name: long_board_1, position: [0.05, -0.62, 0.018], yaw_deg: 90}
        - {name: long_board_2, position: [0.05, -0.62, 0.0], yaw_deg: 90}
    short_board:              # a stack of two top/bottom boards
      grasp_height: 0.018     # the top face: the open fingertips, 13.8 mm below the tool, clear the table
      size: [0.15, 0.40, 0.018]
      approach_distance: 0.06   # as the shelf game's shelf
      lift_height: 0.08
      tool_rotations_deg: [0, 180]
      slots:
        - {name: short_board_1, position: [0.30, -0.42, 0.018], yaw_deg: 90}
        - {name: short_board_2, position: [0.30, -0.42, 0.0], yaw_deg: 90}
    connector:                # 30 mm cubes in a tray beside the short boards: any quarter turn.
                              # Two slots, 0.09 m apart (refilled): in four, a 2 x 2 grid 0.07-0.08
                              # m apart, the open fingers came within the clearance of another
      grasp_height: 0.015
      size: [0.03, 0.03, 0.03]
      approach_distance: 0.05   # the fingertips 21 mm over its top (0.08 before)
      lift_height: 0.06
      tool_rotations_deg: [0, 90, 180, 270]
      slots:
        - {name: connector_1, position: [-0.06, -0.40, 0.0], yaw_deg: 0}
        - {name: connector_2, position: [0.03, -0.40, 0.0], yaw_deg: 0}
    shelf:                    # a stack of three shelves
      grasp_height: 0.018     # the top face: the open fingertips, 13.8 mm below the tool, clear the table
      size: [0.15, 0.38, 0.018]
      approach_distance: 0.06   # as the shelf game's shelf
      lift_height: 0.08
      tool_rotations_deg: [0, 180]
      slots:
        - {name: bookcase_shelf_1, position: [0.35, -0.22, 0.036], yaw_deg: 90}
        - {name: bookcase_shelf_2, position: [0.35, -0.22, 0.018], yaw_deg: 90}
        - {name: bookcase_shelf_3, position: [0.35, -0.22, 0.0], yaw_deg: 90}

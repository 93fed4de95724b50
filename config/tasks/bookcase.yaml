# A reconstruction of the paper's IKEA bookcase (Sec. IV): 17 parts of 4 types, 32 connections.
# Parts: 2 long side boards, a short top and bottom board, 5 shelves, 8 connectors.
# Connections: 8 connector insertions (c1..c8), the top and bottom boards joined to each side
# board (top_l, top_r, bottom_l, bottom_r) and every shelf joined to the side boards with two
# screws on each side (sh<i>_l1, sh<i>_l2, sh<i>_r1, sh<i>_r2).
name: bookcase
parts: [long_board, short_board, connector, shelf]
primary_actions:
  - c1
  - c2
  - c3
  - c4
  - c5
  - c6
  - c7
  - c8
  - top_l
  - top_r
  - bottom_l
  - bottom_r
  - sh1_l1
  - sh1_l2
  - sh1_r1
  - sh1_r2
  - sh2_l1
  - sh2_l2
  - sh2_r1
  - sh2_r2
  - sh3_l1
  - sh3_l2
  - sh3_r1
  - sh3_r2
  - sh4_l1
  - sh4_l2
  - sh4_r1
  - sh4_r2
  - sh5_l1
  - sh5_l2
  - sh5_r1
  - sh5_r2
secondary_actions:
  long_board_left: long_board
  long_board_right: long_board
  top_board: short_board
  bottom_board: short_board
  connector1: connector
  connector2: connector
  connector3: connector
  connector4: connector
  connector5: connector
  connector6: connector
  connector7: connector
  connector8: connector
  shelf1: shelf
  shelf2: shelf
  shelf3: shelf
  shelf4: shelf
  shelf5: shelf
# The parts each connection needs (for events_from: needs).
needs:
  c1: [connector]
  c2: [connector]
  c3: [connector]
  c4: [connector]
  c5: [connector]
  c6: [connector]
  c7: [connector]
  c8: [connector]
  top_l: [long_board, short_board]
  top_r: [long_board, short_board]
  bottom_l: [long_board, short_board]
  bottom_r: [long_board, short_board]
  sh1_l1: [shelf]
  sh1_l2: [shelf]
  sh1_r1: [shelf]
  sh1_r2: [shelf]
  sh2_l1: [shelf]
  sh2_l2: [shelf]
  sh2_r1: [shelf]
  sh2_r2: [shelf]
  sh3_l1: [shelf]
  sh3_l2: [shelf]
  sh3_r1: [shelf]
  sh3_r2: [shelf]
  sh4_l1: [shelf]
  sh4_l2: [shelf]
  sh4_r1: [shelf]
  sh4_r2: [shelf]
  sh5_l1: [shelf]
  sh5_l2: [shelf]
  sh5_r1: [shelf]
  sh5_r2: [shelf]
# No `timing:` key: no bookcase round times exist (the task is reconstructed), so
# `assembly_assist simulate` uses the defaults of anticipation/timing.py (from the shelf game).

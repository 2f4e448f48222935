# The native split: 30 episodes drawn by `contextflow split native --count 30 --seed 1`.
# Houses are regenerated from their seed; `digest` catches a changed generator.
split: native
generator: 2
seed: 1
episodes:
  - id: native-0000
    house: { seed: 6058553163662224437, rooms: 10 }
    digest: "dc1691b4b1550fe0"
    start: [10.65, 0.59, 90]
    goal: [5.65, 2.85]
    goal_class: towel
    instruction: "Walk past the washer, then leave the laundry through the door. Enter the bathroom. Wait by the towel."
  - id: native-0001
    house: { seed: 17459267982985422922, rooms: 10 }
    digest: "d48fb90444b25f84"
    start: [18, 1.29, 195]
    goal: [1.45, 1.95]
    goal_class: plant
    instruction: "Leave the foyer through the glass door. Turn left into the hallway and then go past the plant. Go through the door on your left into the office and then stop in front of the plant."
  - id: native-0002
    house: { seed: 10413238728599069791, rooms: 8 }
    digest: "dd8eb41460885d49"
    start: [11.61, 1.37, 195]
    goal: [1.55, 8.35]
    goal_class: cabinet
    instruction: "Leave the bedroom through the door, then go left into the hallway. Go straight into the office. Go past the desk. Go through the door into the laundry. Stop when you reach the cabinet."
  - id: native-0003
    house: { seed: 14767924293535915145, rooms: 5 }
    digest: "8514819dda587393"
    start: [8.21, 1.58, 90]
    goal: [1.35, 7.85]
    goal_class: sink
    instruction: "Go past the table and walk out of the living room. Go straight into the hallway. Continue past the painting, then go through the wooden door into the bathroom. Stop when you reach the sink."
  - id: native-0004
    house: { seed: 7721895039149562014, rooms: 12 }
    digest: "c9757af5ea123b0d"
    start: [21.44, 8.13, 300]
    goal: [5.55, 7.25]
    goal_class: sink
    instruction: "Walk past the sink. Walk out of the bathroom and go right into the hallway. Go past the banister. Go through the door into the laundry and stop in front of the sink."
  - id: native-0005
    house: { seed: 675865784763208883, rooms: 10 }
    digest: "dc4a6aef61265dcb"
    start: [0.72, 7.54, 300]
    goal: [9.05, 6.45]
    goal_class: fridge
    instruction: "Pass the washer. Leave the laundry through the door and turn right into the laundry. Continue past the washer. Enter the hallway, then go through the door on your left into the kitchen. Stop in front of the fridge."
  - id: native-0006
    house: { seed: 12076580604086407368, rooms: 12 }
    digest: "cb791818cd8b8c69"
    start: [3.67, 3.49, 330]
    goal: [10.55, 8.85]
    goal_class: tv
    instruction: "Exit the bedroom through the door. Turn right into the hallway. Enter the door on the left to reach the bedroom and stop in front of the tv."
  - id: native-0007
    house: { seed: 5030551349700054237, rooms: 7 }
    digest: "985652989124a576"
    start: [1.35, 3, 75]
    goal: [9.65, 7.15]
    goal_class: bed
    instruction: "Walk out of the laundry and then go straight into the hallway. Continue past the banister, then continue into the dining room. Walk past the chair. Enter the door on the right to reach the bedroom. Wait by the bed."
  - id: native-0008
    house: { seed: 16431266169023252722, rooms: 4 }
    digest: "50c78f021dbb7ec0"
    start: [1.9, 8.81, 255]
    goal: [0.95, 1.25]
    goal_class: lamp
    instruction: "Go past the sink and leave the bathroom through the double doors. Turn right and enter the hallway and then go through the door into the bedroom. Stop in front of the lamp."
  - id: native-0009
    house: { seed: 9385236914636899591, rooms: 10 }
    digest: "100e3d116fc03352"
    start: [10.66, 1.8, 240]
    goal: [15.35, 7.75]
    goal_class: mirror
    instruction: "Pass the sink and then leave the bathroom through the door. Turn left into the kitchen and go past the table. Continue into the hallway and continue past the painting. Turn left through the glass door into the bedroom. Wait by the mirror."
  - id: native-0010
    house: { seed: 2339207660250546460, rooms: 9 }
    digest: "324c03daea066e83"
    start: [8.15, 6.57, 90]
    goal: [13.95, 1.15]
    goal_class: sink
    instruction: "Walk out of the office. Turn right and enter the laundry. Go past the sink. Continue into the hallway. Walk past the painting. Go through the archway into the bathroom. Wait by the sink."
  - id: native-0011
    house: { seed: 13739922479573744945, rooms: 6 }
    digest: "924f2e8b46c0417c"
    start: [5.63, 7.47, 240]
    goal: [2.15, 8.25]
    goal_class: chair
    instruction: "Pass the table. Exit the kitchen through the double doors and then turn right into the hallway. Enter the archway on the right to reach the dining room and stop when you reach the chair."
  - id: native-0012
    house: { seed: 6693893225187391814, rooms: 12 }
    digest: "b363a55de2076e7d"
    start: [19.13, 1.27, 90]
    goal: [3.95, 1.35]
    goal_class: sink
    instruction: "Walk out of the bathroom. Continue into the dining room. Go past the chair and then go straight into the hallway. Go through the archway into the laundry. Stop next to the sink."
  - id: native-0013
    house: { seed: 18094608044510590299, rooms: 10 }
    digest: "279b983dc8d3e2be"
    start: [4.97, 5.14, 120]
    goal: [16.35, 5.95]
    goal_class: armchair
    instruction: "Go past the toilet and then walk out of the bathroom. Go left into the hallway. Go through the double doors on your left into the bedroom. Stop in front of the armchair."
  - id: native-0014
    house: { seed: 11048578790124237168, rooms: 6 }
    digest: "befe1ee6c9e0b16d"
    start: [8.86, 1.74, 270]
    goal: [4.65, 6.45]
    goal_class: sink
    instruction: "Go past the desk, then leave the office through the sliding door. Go left into the hallway, then walk past the plant. Go through the door into the kitchen. Stop next to the sink."
  - id: native-0015
    house: { seed: 4002549535737884037, rooms: 12 }
    digest: "d39969d93335ab39"
    start: [16.95, 0.64, 15]
    goal: [10.15, 6.65]
    goal_class: towel
    instruction: "Go past the stairs and then exit the foyer through the wooden door. Turn left into the hallway, then enter the bedroom. Go past the bed. Go through the door into the bathroom. Stop when you reach the towel."
  - id: native-0016
    house: { seed: 15403264355061082522, rooms: 7 }
    digest: "3ccc12eec5847136"
    start: [3.74, 2.98, 105]
    goal: [1.45, 1.95]
    goal_class: toilet
    instruction: "Walk out of the closet. Turn left and enter the hallway. Go through the wooden door into the bathroom. Stop next to the toilet."
  - id: native-0017
    house: { seed: 8357235100674729391, rooms: 8 }
    digest: "5d139da2823ab070"
    start: [3.63, 7.15, 225]
    goal: [9.15, 2.05]
    goal_class: fridge
    instruction: "Walk out of the bedroom. Continue into the hallway. Walk past the plant and go right into the office. Continue past the desk. Go through the double doors on your right into the kitchen and then wait by the fridge."
  - id: native-0018
    house: { seed: 1311205846288376260, rooms: 5 }
    digest: "702df08ccd923cfb"
    start: [1.3, 7.83, 0]
    goal: [7.05, 1.25]
    goal_class: lamp
    instruction: "Pass the table and exit the kitchen through the door. Go straight into the hallway and turn left and enter the bedroom. Walk past the painting, then enter the wooden door on the left to reach the living room. Stop in front of the lamp."
  - id: native-0019
    house: { seed: 12711920665611574745, rooms: 12 }
    digest: "2d00516f7f8a3d4a"
    start: [12.91, 7.91, 75]
    goal: [8.75, 7.45]
    goal_class: sink
    instruction: "Walk past the desk and leave the office through the archway. Turn right into the hallway. Enter the glass door on the right to reach the laundry. Stop in front of the sink."
  - id: native-0020
    house: { seed: 5665891411225221614, rooms: 9 }
    digest: "882cc22ececb9cd5"
    start: [6.44, 1.27, 285]
    goal: [12.75, 1.25]
    goal_class: toilet
    instruction: "Exit the closet through the door. Turn right and enter the hallway, then continue into the laundry. Go past the sink. Go through the door into the bathroom, then wait by the toilet."
  - id: native-0021
    house: { seed: 17066606230548420099, rooms: 10 }
    digest: "027f00b76ae95589"
    start: [5.55, 6.97, 345]
    goal: [4.45, 2.35]
    goal_class: plant
    instruction: "Walk past the table, then exit the kitchen through the door. Turn right and enter the hallway. Continue past the banister. Turn left through the glass door into the living room, then wait by the plant."
  - id: native-0022
    house: { seed: 2974547721775713837, rooms: 12 }
    digest: "5f527f5a486b1d88"
    start: [5.62, 1.13, 255]
    goal: [16.95, 7.75]
    goal_class: banister
    instruction: "Exit the kitchen through the door. Turn right and enter the office. Go past the desk and go left into the bedroom. Go past the bed and then go straight into the hallway. Continue into the bedroom and then go past the mirror. Enter the door on the right to reach the foyer, then stop in front of the banister."
  - id: native-0023
    house: { seed: 14375262541098912322, rooms: 4 }
    digest: "8f0df548fc3ea772"
    start: [5.12, 6.59, 240]
    goal: [5.25, 1.65]
    goal_class: fridge
    instruction: "Go past the bed. Exit the bedroom through the wooden door and then go left into the hallway. Go through the double doors into the kitchen and then stop in front of the fridge."
  - id: native-0024
    house: { seed: 7329233286712559191, rooms: 6 }
    digest: "4f8a6ea10453c935"
    start: [2.3, 7.65, 255]
    goal: [8.85, 7.75]
    goal_class: cabinet
    instruction: "Go past the table. Exit the dining room through the double doors. Go left into the hallway. Go past the plant. Go through the door into the laundry. Stop in front of the cabinet."
  - id: native-0025
    house: { seed: 283204032326206060, rooms: 9 }
    digest: "d258aade6f1cd90a"
    start: [12.65, 1.94, 345]
    goal: [8.85, 0.95]
    goal_class: plant
    instruction: "Walk past the painting. Leave the bedroom through the wooden door. Turn left and enter the hallway. Go through the door into the office and then stop in front of the plant."
  - id: native-0026
    house: { seed: 11683918851649404545, rooms: 5 }
    digest: "c08b5cf33f440d86"
    start: [0.99, 6.23, 30]
    goal: [6.35, 1.65]
    goal_class: lamp
    instruction: "Walk past the sink. Walk out of the bathroom. Enter the hallway and then go through the wooden door into the bedroom. Stop when you reach the lamp."
  - id: native-0027
    house: { seed: 4637889597263051414, rooms: 9 }
    digest: "d37da799ed8b67f0"
    start: [8.16, 2.18, 30]
    goal: [2.45, 6.15]
    goal_class: sink
    instruction: "Go past the sink and exit the laundry through the double doors. Continue into the hallway. Walk past the banister and enter the double doors on the right to reach the bathroom. Wait by the sink."
  - id: native-0028
    house: { seed: 16038604416586249899, rooms: 12 }
    digest: "a38603b5dd245b4e"
    start: [21.99, 7.95, 330]
    goal: [21.35, 1.65]
    goal_class: sink
    instruction: "Pass the bed and then exit the bedroom through the sliding door. Turn left and enter the hallway. Enter the door on the right to reach the laundry. Wait by the sink."
  - id: native-0029
    house: { seed: 8992575162199896768, rooms: 4 }
    digest: "ff730f2489814b09"
    start: [6.62, 1.33, 210]
    goal: [5.75, 6.85]
    goal_class: bed
    instruction: "Walk past the table. Exit the kitchen through the glass door. Turn right and enter the hallway. Enter the glass door on the left to reach the bedroom, then stop when you reach the bed."

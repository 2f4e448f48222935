# The stress split: 30 episodes drawn by `contextflow split stress --count 30 --seed 2`.
# Houses are regenerated from their seed; `digest` catches a changed generator.
split: stress
generator: 2
seed: 2
episodes:
  - id: stress-0000
    house: { seed: 12956822331961965789, rooms: 10 }
    digest: "a62a51eb2cf3c9d7"
    start: [17.76, 0.86, 165]
    goal: [11.25, 1.45]
    goal_class: mirror
    diagnostic: handoff
    instruction: "Exit the kitchen and keep going. Treat the painting as an intermediate point, not the endpoint. Then go through the door into the bathroom and stop only at the mirror."
    original: "Pass the table. Walk out of the kitchen. Enter the bathroom. Stop when you reach the mirror."
  - id: stress-0001
    house: { seed: 5910793077575612658, rooms: 4 }
    digest: "932e4edad537df2b"
    start: [6.15, 1.91, 270]
    goal: [5.65, 6.65]
    goal_class: mirror
    diagnostic: handoff
    instruction: "Exit the bedroom, traverse the hallway and keep going. Treat the painting as an intermediate point, not the endpoint. Then turn right through the door into the bathroom and stop only at the mirror."
    original: "Walk out of the bedroom, then turn left into the hallway. Enter the door on the right to reach the bathroom. Wait by the mirror."
  - id: stress-0002
    house: { seed: 17311507896898811143, rooms: 9 }
    digest: "5022dee8a8bcf11c"
    start: [4.79, 7.96, 225]
    goal: [16.35, 1.95]
    goal_class: armchair
    diagnostic: promotion
    instruction: "Complete the route as ordered stages: leave the closet, traverse the hallway, go through the glass door into the office, then stop at the armchair."
    original: "Exit the closet through the sliding door. Go left into the hallway. Go through the glass door into the office and stop next to the armchair."
  - id: stress-0003
    house: { seed: 10265478642512458012, rooms: 8 }
    digest: "e515df7c59ed083b"
    start: [2.06, 6.44, 345]
    goal: [10.35, 1.35]
    goal_class: fridge
    diagnostic: promotion
    instruction: "Complete the route as ordered stages: leave the dining room, cross the bathroom past the toilet, follow the hallway past the banister, turn right through the door into the kitchen, then stop at the fridge."
    original: "Go past the table. Exit the dining room through the sliding door. Turn right and enter the bathroom and continue past the toilet. Continue into the hallway and go past the banister. Enter the door on the right to reach the kitchen. Stop when you reach the fridge."
  - id: stress-0004
    house: { seed: 3219449388126104881, rooms: 5 }
    digest: "c4cc20d5fa36153f"
    start: [8.5, 6.65, 135]
    goal: [7.35, 1.55]
    goal_class: bed
    diagnostic: promotion
    instruction: "Complete the route as ordered stages: leave the bedroom, cross the kitchen past the table, follow the hallway past the banister, turn left through the door into the bedroom, then stop at the bed."
    original: "Walk past the bed and then walk out of the bedroom. Go left into the kitchen. Walk past the table, then continue into the hallway. Walk past the banister. Go through the door on your left into the bedroom. Stop in front of the bed."
  - id: stress-0005
    house: { seed: 14620164207449303366, rooms: 11 }
    digest: "1f6de2595095dece"
    start: [9.77, 1.27, 150]
    goal: [5.95, 1.45]
    goal_class: sofa
    diagnostic: repair
    instruction: "Follow the completed prefix if a local doorway or turn is missed: first exit the bedroom; after that, repair only the next turn if needed, go through the sliding door into the living room, and stop at the sofa."
    original: "Walk past the bed. Walk out of the bedroom. Enter the living room, then stop when you reach the sofa."
  - id: stress-0006
    house: { seed: 7574134953062950235, rooms: 8 }
    digest: "9b87199bc551014b"
    start: [1.93, 6.02, 195]
    goal: [9.95, 6.65]
    goal_class: sofa
    diagnostic: handoff
    instruction: "Exit the kitchen, follow the hallway past the banister and keep going. Treat the bed as an intermediate point, not the endpoint. Then turn left through the wooden door into the living room and stop only at the sofa."
    original: "Leave the kitchen through the door. Go left into the hallway, then go past the banister. Go through the wooden door on your left into the living room. Wait by the sofa."
  - id: stress-0007
    house: { seed: 4882791263613442458, rooms: 5 }
    digest: "48333d0b0a7fcec7"
    start: [4.96, 1.59, 270]
    goal: [4.95, 6.65]
    goal_class: toilet
    diagnostic: repair
    instruction: "Follow the completed prefix if a local doorway or turn is missed: first exit the bedroom; after that, traverse the hallway, repair only the next turn if needed, go through the glass door into the bathroom, and stop at the toilet."
    original: "Go past the rug. Leave the bedroom through the wooden door and continue into the hallway. Go through the glass door into the bathroom and then stop in front of the toilet."
  - id: stress-0008
    house: { seed: 16283506082936640943, rooms: 11 }
    digest: "88ea40bf036657b3"
    start: [17.6, 7.69, 90]
    goal: [5.85, 8.15]
    goal_class: stairs
    diagnostic: promotion
    instruction: "Complete the route as ordered stages: leave the bathroom, follow the hallway past the painting, turn right through the wooden door into the foyer, then stop at the stairs."
    original: "Walk out of the bathroom. Turn right into the hallway, then walk past the painting. Enter the wooden door on the right to reach the foyer. Stop in front of the stairs."
  - id: stress-0009
    house: { seed: 9237476828550287812, rooms: 9 }
    digest: "61419703b2e813b8"
    start: [4.64, 1.36, 165]
    goal: [15.15, 2.55]
    goal_class: table
    diagnostic: executor_context
    instruction: "Use local motion appropriate to each route context: turn through the bedroom doorway, traverse the hallway, turn right through the door into the living room, and slow for the final approach to the table."
    original: "Leave the bedroom through the sliding door and turn right into the hallway. Go through the door on your right into the living room. Wait by the table."
  - id: stress-0010
    house: { seed: 2191447574163934681, rooms: 4 }
    digest: "754ec1ac88a29de1"
    start: [4.98, 7.9, 75]
    goal: [2.15, 1.55]
    goal_class: table
    diagnostic: promotion
    instruction: "Complete the route as ordered stages: leave the bathroom, follow the hallway past the banister, turn left through the door into the kitchen, then stop at the table."
    original: "Walk past the sink. Exit the bathroom through the double doors. Turn right into the hallway and continue past the banister. Turn left through the door into the kitchen and then wait by the table."
  - id: stress-0011
    house: { seed: 13592162393487133166, rooms: 5 }
    digest: "6e7809461a78ec52"
    start: [6, 6.91, 255]
    goal: [4.85, 2.45]
    goal_class: rug
    diagnostic: handoff
    instruction: "Exit the bathroom, traverse the hallway and keep going. Treat the door as an intermediate point, not the endpoint. Then go through the door into the bedroom and stop only at the rug."
    original: "Go past the sink and walk out of the bathroom. Continue into the hallway and go through the door into the bedroom. Wait by the rug."
  - id: stress-0012
    house: { seed: 6546133139100780035, rooms: 12 }
    digest: "e3ad44c7a55ff932"
    start: [9.67, 7.62, 15]
    goal: [9.25, 1.55]
    goal_class: sink
    diagnostic: repair
    instruction: "Follow the completed prefix if a local doorway or turn is missed: first exit the closet; after that, traverse the hallway, repair only the next turn if needed, go through the door into the bathroom, and stop at the sink."
    original: "Leave the closet through the archway and enter the hallway. Go through the door into the bathroom. Stop next to the sink."
  - id: stress-0013
    house: { seed: 17946847958423978520, rooms: 5 }
    digest: "43b8bc2d7b74c081"
    start: [6.48, 5.89, 345]
    goal: [10.95, 7.55]
    goal_class: fridge
    diagnostic: handoff
    instruction: "Exit the bedroom and keep going. Treat the cabinet as an intermediate point, not the endpoint. Then go through the archway into the kitchen and stop only at the fridge."
    original: "Leave the bedroom through the archway. Enter the kitchen, then stop next to the fridge."
  - id: stress-0014
    house: { seed: 10900818704037625389, rooms: 5 }
    digest: "a922ead9923f2b4c"
    start: [6.68, 0.59, 0]
    goal: [1.95, 1.35]
    goal_class: toilet
    diagnostic: executor_context
    instruction: "Use local motion appropriate to each route context: turn through the bedroom doorway, follow the hallway past the painting, go through the door into the bathroom, and slow for the final approach to the toilet."
    original: "Exit the bedroom through the wooden door. Go left into the hallway. Continue past the painting. Go through the door into the bathroom. Stop in front of the toilet."
  - id: stress-0015
    house: { seed: 3854789449651272258, rooms: 11 }
    digest: "bdfe4ddd8b0f88ca"
    start: [9.28, 7.32, 270]
    goal: [19.75, 6.55]
    goal_class: banister
    diagnostic: promotion
    instruction: "Complete the route as ordered stages: leave the laundry, cross the closet, cross the dining room past the table, traverse the hallway, turn left through the door into the foyer, then stop at the banister."
    original: "Walk past the washer. Leave the laundry through the door, then enter the closet. Turn right and enter the dining room. Go past the table and enter the hallway. Turn left through the door into the foyer, then stop when you reach the banister."
  - id: stress-0016
    house: { seed: 12564160579524962966, rooms: 10 }
    digest: "a92ed8c6da335a92"
    start: [11.79, 1.05, 240]
    goal: [11.95, 6.85]
    goal_class: toilet
    diagnostic: repair
    instruction: "Follow the completed prefix if a local doorway or turn is missed: first exit the living room; after that, repair only the next turn if needed, go through the wooden door into the bathroom, and stop at the toilet."
    original: "Leave the living room through the wooden door and enter the bathroom. Stop next to the toilet."
  - id: stress-0017
    house: { seed: 5518131325138609835, rooms: 4 }
    digest: "33fd4c5cbbfda3a4"
    start: [4.42, 6.89, 75]
    goal: [5.15, 2.25]
    goal_class: bathtub
    diagnostic: handoff
    instruction: "Exit the bedroom, traverse the hallway and keep going. Treat the sink as an intermediate point, not the endpoint. Then turn left through the door into the bathroom and stop only at the bathtub."
    original: "Pass the bed. Leave the bedroom through the wooden door. Enter the hallway, then go through the door on your left into the bathroom. Wait by the bathtub."
  - id: stress-0018
    house: { seed: 16918846144461808320, rooms: 9 }
    digest: "669e2d8cd9c01e27"
    start: [13.22, 7.69, 330]
    goal: [4.45, 6.65]
    goal_class: bed
    diagnostic: executor_context
    instruction: "Use local motion appropriate to each route context: turn through the kitchen doorway, cross the bedroom past the bed, follow the hallway past the painting, turn right through the sliding door into the bedroom, and slow for the final approach to the bed."
    original: "Walk past the table and walk out of the kitchen. Continue into the bedroom and continue past the bed. Turn right and enter the hallway. Walk past the painting and then enter the sliding door on the right to reach the bedroom. Stop next to the bed."
  - id: stress-0019
    house: { seed: 2826787635689102058, rooms: 6 }
    digest: "ebfdd2a10178ecff"
    start: [9.8, 8.29, 330]
    goal: [7.65, 1.75]
    goal_class: fridge
    diagnostic: promotion
    instruction: "Complete the route as ordered stages: leave the bedroom, traverse the hallway, go through the wooden door into the kitchen, then stop at the fridge."
    original: "Walk past the bed. Walk out of the bedroom, then enter the hallway. Go through the wooden door into the kitchen. Stop in front of the fridge."
  - id: stress-0020
    house: { seed: 14227502455012300543, rooms: 12 }
    digest: "b15852f35ae69beb"
    start: [13.16, 5.36, 30]
    goal: [19.55, 1.05]
    goal_class: tv
    diagnostic: repair
    instruction: "Follow the completed prefix if a local doorway or turn is missed: first exit the laundry; after that, traverse the hallway, repair only the next turn if needed, turn right through the double doors into the bedroom, and stop at the tv."
    original: "Leave the laundry through the door. Continue into the hallway and then turn right through the double doors into the bedroom. Stop when you reach the tv."
  - id: stress-0021
    house: { seed: 7181473200625947412, rooms: 11 }
    digest: "8806878907f8fd4e"
    start: [9.26, 1.44, 135]
    goal: [7.75, 6.65]
    goal_class: painting
    diagnostic: repair
    instruction: "Follow the completed prefix if a local doorway or turn is missed: first exit the office; after that, traverse the hallway, repair only the next turn if needed, go through the glass door into the bedroom, and stop at the painting."
    original: "Walk past the desk, then leave the office through the door. Turn left and enter the hallway. Go through the glass door into the bedroom and stop next to the painting."
  - id: stress-0022
    house: { seed: 135443946239594281, rooms: 11 }
    digest: "bf70d30c2d1c4a36"
    start: [13.4, 1.82, 225]
    goal: [20.65, 1.25]
    goal_class: tv
    diagnostic: executor_context
    instruction: "Use local motion appropriate to each route context: turn through the laundry doorway, traverse the hallway, go through the door into the bedroom, and slow for the final approach to the tv."
    original: "Leave the laundry through the double doors, then turn right and enter the hallway. Go through the door into the bedroom and stop when you reach the tv."
  - id: stress-0023
    house: { seed: 4490129511176439635, rooms: 9 }
    digest: "9ce3945b89c846fa"
    start: [12.88, 6.65, 75]
    goal: [5.15, 7.25]
    goal_class: banister
    diagnostic: handoff
    instruction: "Exit the foyer, follow the hallway past the banister and keep going. Treat the banister as an intermediate point, not the endpoint. Then go through the door into the foyer and stop only at the banister."
    original: "Walk out of the foyer, then enter the hallway. Walk past the banister and then go through the door into the foyer. Stop when you reach the banister."
  - id: stress-0024
    house: { seed: 8844815076113284989, rooms: 6 }
    digest: "07de6874fec5aed9"
    start: [5.39, 0.82, 30]
    goal: [9.35, 1.65]
    goal_class: cabinet
    diagnostic: promotion
    instruction: "Complete the route as ordered stages: leave the bathroom, traverse the hallway, turn right through the door into the bedroom, then stop at the cabinet."
    original: "Go past the sink. Walk out of the bathroom. Turn right into the hallway. Turn right through the door into the bedroom and stop in front of the cabinet."
  - id: stress-0025
    house: { seed: 1798785821726931858, rooms: 8 }
    digest: "cec7cb007e0a455c"
    start: [2.68, 2.42, 105]
    goal: [8.75, 2.75]
    goal_class: table
    diagnostic: executor_context
    instruction: "Use local motion appropriate to each route context: turn through the bedroom doorway, cross the bedroom past the bed, follow the hallway past the plant, turn right through the door into the kitchen, and slow for the final approach to the table."
    original: "Walk past the bed and leave the bedroom through the door. Turn left into the bedroom. Go past the bed. Go right into the hallway and go past the plant. Enter the door on the right to reach the kitchen and then stop in front of the table."
  - id: stress-0026
    house: { seed: 13199500641050130343, rooms: 7 }
    digest: "ff645f3b73f1ff0f"
    start: [9.83, 6.61, 60]
    goal: [5.65, 1.85]
    goal_class: washer
    diagnostic: handoff
    instruction: "Exit the bathroom, cross the bedroom past the bed, traverse the hallway and keep going. Treat the archway as an intermediate point, not the endpoint. Then go through the archway into the laundry and stop only at the washer."
    original: "Walk past the sink, then leave the bathroom through the wooden door. Turn left and enter the bedroom. Continue past the bed. Turn left and enter the hallway. Go through the archway into the laundry. Stop in front of the washer."
  - id: stress-0027
    house: { seed: 6153471386663777212, rooms: 8 }
    digest: "d7a3e5b98e73e05a"
    start: [13.22, 2.03, 90]
    goal: [9.05, 7.65]
    goal_class: towel
    diagnostic: promotion
    instruction: "Complete the route as ordered stages: leave the bedroom, cross the laundry past the cabinet, traverse the hallway, go through the double doors into the bathroom, then stop at the towel."
    original: "Pass the bed and then exit the bedroom through the door. Go right into the laundry. Walk past the cabinet. Go straight into the hallway. Go through the double doors into the bathroom, then stop next to the towel."
  - id: stress-0028
    house: { seed: 17554186205986975697, rooms: 6 }
    digest: "46920f757432e384"
    start: [3.88, 8.01, 75]
    goal: [8.35, 2.65]
    goal_class: mirror
    diagnostic: executor_context
    instruction: "Use local motion appropriate to each route context: turn through the bedroom doorway, traverse the hallway, turn right through the double doors into the bathroom, and slow for the final approach to the mirror."
    original: "Pass the bed. Exit the bedroom through the wooden door. Go straight into the hallway. Enter the double doors on the right to reach the bathroom. Stop in front of the mirror."
  - id: stress-0029
    house: { seed: 10508156951600622566, rooms: 9 }
    digest: "485ade02e22b73e4"
    start: [14.96, 1.05, 225]
    goal: [15.85, 7.25]
    goal_class: sink
    diagnostic: repair
    instruction: "Follow the completed prefix if a local doorway or turn is missed: first exit the bedroom; after that, traverse the hallway, repair only the next turn if needed, go through the wooden door into the bathroom, and stop at the sink."
    original: "Walk past the bed. Walk out of the bedroom. Continue into the hallway. Go through the wooden door into the bathroom. Stop when you reach the sink."

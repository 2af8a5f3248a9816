# A trial for Table II: the shelf observation without the finger opening. A box-trained
# policy reads a wider can's or bottle's opening as "not holding" and re-grasps (drops it).
params:
  observe_opening: false

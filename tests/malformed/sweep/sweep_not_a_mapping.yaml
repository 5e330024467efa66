# defect: sweep holds a list
sweep:
  - name: cases

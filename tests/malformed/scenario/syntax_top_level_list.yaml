# defect: a list at the top level
- name: case
- name: other

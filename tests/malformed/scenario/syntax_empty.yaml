# defect: an empty file

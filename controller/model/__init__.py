"""The bellow model (model.md section 2): design parameters, the SDC form and its exact sampling."""

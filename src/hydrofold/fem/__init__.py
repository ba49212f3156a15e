"""Reference elements, quadrature and kinematics."""

from .elements import ELEMENT_TYPES, ReferenceElement, get_element
from .quadrature import QuadratureRule, simplex_rule, tensor_rule

__all__ = ["ELEMENT_TYPES", "QuadratureRule", "ReferenceElement", "get_element",
           "simplex_rule", "tensor_rule"]

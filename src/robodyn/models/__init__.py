"""The paper's structured neural robot models (NIIM, IIM) and their files."""

from .files import FORMAT_VERSION, load_model, save_model
from .network import StructuredNetwork
from .structured import IIM, NIIM, SingularInertiaWarning, StructuredModel

__all__ = ["NIIM", "IIM", "StructuredModel", "StructuredNetwork", "SingularInertiaWarning",
           "load_model", "save_model", "FORMAT_VERSION"]

"""The bottom layer, imported by every other and importing none: message dataclasses and enums
(messages), the structure's data shape (structure), the topic table (topics), time bases and
conversion (timebase), value checks (validation) and where config/ is (files)."""

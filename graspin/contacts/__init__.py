"""Contacts: where and how fingers touch the object (models, friction, shapes)."""

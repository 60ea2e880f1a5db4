"""Forces: internal-force selection (QP/LP), force limits, stability and slip."""

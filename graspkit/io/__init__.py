"""What graspkit writes for other tools: USD/GLB export, rigs, previews, the report page, provenance, info, doctor."""

"""DAG passes, one per module, each named after its one public function."""

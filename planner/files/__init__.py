"""File formats: problem files (native and course JSON), path files, one atomic writer, input errors."""

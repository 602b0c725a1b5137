cdef int check_status(int status, str context) except -1

# Builds the example against the repository's include/ and target/release/libr4.a.
ROOT ?= ../..
CXXFLAGS ?= -std=c++17 -O2 -Wall -Wextra -Werror
LIBS = -lgcc_s -lutil -lrt -lpthread -lm -ldl

cpp_controller: main.cpp $(ROOT)/include/r4.hpp $(ROOT)/include/r4.h $(ROOT)/target/release/libr4.a
	$(CXX) $(CXXFLAGS) -I$(ROOT)/include main.cpp $(ROOT)/target/release/libr4.a $(LIBS) -o $@

$(ROOT)/target/release/libr4.a:
	cd $(ROOT) && cargo build --release -p r4-ffi

clean:
	rm -f cpp_controller

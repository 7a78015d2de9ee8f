# dtfcn images: a build stage with the toolchain, and a runtime stage with
# the binaries and only the shared libraries they load. deploy/image.sh
# builds it (podman or docker); deploy/README.md has its sizes.
FROM debian:bookworm-slim AS build
# What the base image has: the runtime stage copies only what it lacks.
RUN dpkg-query -W -f '${Package}\n' > /base-packages.txt
COPY deploy/install-deps.sh /src/deploy/install-deps.sh
RUN bash /src/deploy/install-deps.sh --build
COPY . /src
# ccache's folder outlives the build, so a rebuild after a small change is quick.
RUN --mount=type=cache,target=/root/.cache/ccache \
    cmake -S /src -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release -DDTFCN_BUILD_TESTS=OFF \
 && cmake --build /build \
 && cmake --install /build --prefix /opt/dtfcn --strip \
 && python3 /src/deploy/runtime-libs.py /base-packages.txt /opt/dtfcn/lib /opt/dtfcn/bin/*

FROM debian:bookworm-slim
COPY --from=build /opt/dtfcn /opt/dtfcn
# dtfcn render draws text with cairo: fontconfig's settings and one font.
COPY --from=build /etc/fonts /etc/fonts
COPY --from=build /usr/share/fonts/truetype/dejavu /usr/share/fonts/truetype/dejavu
ENV PATH=/opt/dtfcn/bin:$PATH
# Every binary must start: a library the copy missed fails the build here.
RUN echo /opt/dtfcn/lib > /etc/ld.so.conf.d/dtfcn.conf && ldconfig \
 && useradd --system --uid 10001 --home /var/lib/dtfcn --create-home dtfcn \
 && dtfcn-server --help >/dev/null && dtfcn-trainer --help >/dev/null && dtfcn --help >/dev/null
USER dtfcn
WORKDIR /var/lib/dtfcn
# gRPC and Prometheus /metrics of dtfcn-server (8500, 9090) and of
# dtfcn-trainer (8501, 9091; run it with --entrypoint dtfcn-trainer). The
# model repository and the datasets are mounted volumes.
EXPOSE 8500 9090 8501 9091
ENTRYPOINT ["dtfcn-server"]
CMD ["--model_repository=/models", "--host=0.0.0.0", "--port=8500", "--metrics_port=9090"]

<!-- sample_border=true with a gaussian filter (stddev 0.6, radius 2.4 px, border 2 px): the samples of the two pixels beyond each film edge are traced and weigh into the pixels at the edge. A tilted checkerboard wall crosses every edge, a hot spot sits on the left edge, a white sphere on the right one and a mirror sphere in the top-left corner. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="320"/>
    <default name="height" value="240"/>
    <default name="max_depth" value="3"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <boolean name="sample_border" value="true"/>
            <rfilter type="gaussian">
                <float name="stddev" value="0.6"/>
            </rfilter>
        </film>
    </sensor>
    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.9, 0.9, 0.88"/></bsdf>
        <shape type="rectangle" id="wall">   <!-- z = -1, facing the camera: a tilted checkerboard -->
        <transform name="to_world"><scale x="4" y="4"/><translate z="-1"/></transform>
        <bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <rgb name="color0" value="0.9, 0.9, 0.88"/>
                <rgb name="color1" value="0.02, 0.02, 0.03"/>
                <transform name="to_uv"><rotate z="1" angle="9"/><scale value="11"/></transform>
            </texture>
        </bsdf>
    </shape>
    <shape type="sphere" id="edge_sphere">   <!-- cut by the right edge -->
        <point name="center" x="1.75" y="-0.2" z="-0.5"/>
        <float name="radius" value="0.35"/>
        <ref id="white"/>
    </shape>
    <shape type="sphere" id="corner_mirror">   <!-- cut by the top-left corner -->
        <point name="center" x="-1.45" y="1.05" z="-0.4"/>
        <float name="radius" value="0.3"/>
        <bsdf type="conductor"/>
    </shape>
    <emitter type="point">   <!-- a sharp hot spot on the wall at the left edge -->
        <point name="position" x="-1.85" y="-0.3" z="-0.8"/>
        <rgb name="intensity" value="1.5, 1.5, 1.5"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="1" y="1.5" z="4"/>
        <rgb name="intensity" value="12, 12, 12"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.3, 0.35, 0.4"/>
    </emitter>
</scene>

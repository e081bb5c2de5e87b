<!-- Delta lights written inside shapes, as exporters write them: a spot inside a moved sphere (the spot keeps its own to_world; the sphere, without a BSDF of its own, gets Mitsuba's black diffuse) and a point light inside a rectangle with a BSDF, both ordinary scene lights in Mitsuba 3.9.1. -->
<scene version="3.0.0">
    <default name="spp" value="4"/>
    <default name="width" value="240"/>
    <default name="height" value="160"/>
    <default name="max_depth" value="2"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 1.5, 5" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="rectangle" id="floor">   <!-- y = -1, normal +y -->
        <transform name="to_world"><matrix value="4 0 0 0   0 0 1 -1   0 -4 0 0   0 0 0 1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.8, 0.75"/></bsdf>
    </shape>
    <shape type="sphere" id="lamp">   <!-- black: it holds an emitter and no BSDF -->
        <transform name="to_world"><scale value="0.4"/><translate x="1.2" y="-0.6" z="0.5"/></transform>
        <emitter type="spot">
            <transform name="to_world"><lookat origin="-1, 2.5, 1" target="-0.5, -1, 0"/></transform>
            <rgb name="intensity" value="15, 12, 9"/>
            <float name="cutoff_angle" value="30"/>
        </emitter>
    </shape>
    <shape type="rectangle" id="panel">   <!-- the point light is not moved by the panel's to_world -->
        <transform name="to_world"><scale value="0.5"/><rotate y="1" angle="30"/><translate x="-1.3" y="-0.3" z="-1"/></transform>
        <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.5, 0.8"/></bsdf></bsdf>
        <emitter type="point">
            <point name="position" x="1.5" y="1" z="1.5"/>
            <rgb name="intensity" value="4, 4, 4"/>
        </emitter>
    </shape>
    <emitter type="constant">
        <rgb name="radiance" value="0.05, 0.06, 0.08"/>
    </emitter>
</scene>
